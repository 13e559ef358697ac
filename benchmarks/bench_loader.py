"""Loader throughput: RadarSegDataset samples/s for ch1 and ch3 at 512x512 with augmentation.

Writes a temporary HDF5 sequence (default 40 scans of random power and labels, a moving
radar), then for each input configuration measures

* ``in-process``: ``ds[i]`` over a shuffled order of every scan, one core;
* ``DataLoader(num_workers=1)``: the same through one worker process (batch 4, persistent).

Goal (issue 2, 12a): >= 200 ch3 samples/s per core. Run::

    python benchmarks/bench_loader.py [--size 512] [--scans 40] [--epochs 3]

Two rows measure the DataLoader alone (a dataset returning one precomputed sample): the
ceiling of one worker's shared-memory transport for samples of these shapes.
The ``--compare`` flag also times a baseline variant side by side (per-pixel ``np.log10``
normalisation and two separate warps per channel: pose, then augmentation) to show what the
lookup table and the single composed warp buy.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from h5_fixtures import straight_poses, write_sequence  # noqa: E402

from ross.datasets.radarseg import RadarSegDataset, invert_se2  # noqa: E402
from ross.datasets.transforms import BevAugment, pixel_warp, planar  # noqa: E402
from ross.geometry import invert  # noqa: E402
from ross.taxonomy import BUSHES, GROUND, OBSTACLES, IGNORE_INDEX, build_remap  # noqa: E402

REMAP = build_remap(["ground", "bushes", "obstacles"], {"ground": GROUND, "bushes": BUSHES, "obstacles": OBSTACLES})


class BaselineDataset(RadarSegDataset):
    """The naive variant: np.log10 per pixel and one warp for the pose, another for augmentation."""

    def __getitem__(self, i: int) -> dict:
        fi, t = int(self._file_idx[i]), int(self._scan_idx[i])
        radar, label, valid = self._datasets(fi)
        size, res = self.size_px, self.resolution_m
        S = self.augment.sample(self.rng()) if self.augment is not None else np.eye(3)
        image = np.empty((self.frames, size, size), dtype=np.float32)
        M_aug = pixel_warp(S, size, res)
        for k, s in enumerate(self.source_scans(t)):
            x = np.log10(1.0 + radar[s].astype(np.float32)) / np.log10(65536.0)
            if s != t:
                T_prev_cur = invert_se2(planar(invert(self.poses[fi][t]) @ self.poses[fi][s]))
                x = cv2.warpAffine(x, pixel_warp(T_prev_cur, size, res), (size, size),
                                   flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
            image[k] = cv2.warpAffine(x, M_aug, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        mask = np.where(valid[t], self.remap[label[t]], IGNORE_INDEX).astype(np.uint8)
        mask = cv2.warpAffine(mask, M_aug, (size, size), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
                              borderValue=IGNORE_INDEX)
        return {"image": torch.from_numpy(image), "mask": torch.from_numpy(mask.astype(np.int64)),
                "sequence": self.infos[fi].sequence, "index": t}


class TransportOnly(torch.utils.data.Dataset):
    """Returns one precomputed sample of the same shapes: the DataLoader's own cost (IPC ceiling)."""

    def __init__(self, like: dict, n: int) -> None:
        self.sample, self.n = like, n

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict:
        return {**self.sample, "index": i}


def in_process(ds: RadarSegDataset, epochs: int) -> float:
    """Samples/s of ``ds[i]`` over ``epochs`` shuffled passes (after one warm-up sample)."""
    order = np.random.default_rng(0).permutation(len(ds))
    ds[int(order[0])]
    n = 0
    start = time.perf_counter()
    for _ in range(epochs):
        for i in order:
            ds[int(i)]
            n += 1
    return n / (time.perf_counter() - start)


def through_loader(ds: torch.utils.data.Dataset, epochs: int, batch_size: int = 4) -> float:
    """Samples/s through DataLoader(num_workers=1), excluding the worker's start-up (first batch)."""
    loader = DataLoader(ds, batch_size=batch_size, shuffle=True, num_workers=1, persistent_workers=True,
                        generator=torch.Generator().manual_seed(0))
    next(iter(loader))
    n = 0
    start = time.perf_counter()
    for _ in range(epochs):
        for batch in loader:
            n += len(batch["index"])
    return n / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512, help="grid size, pixels")
    ap.add_argument("--scans", type=int, default=40, help="scans in the temporary sequence")
    ap.add_argument("--epochs", type=int, default=3, help="passes over the scans per measurement")
    ap.add_argument("--repeats", type=int, default=3, help="measurements per cell; the best is printed")
    ap.add_argument("--compare", action="store_true", help="also time the naive baseline variant")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    cv2.setNumThreads(1)

    with tempfile.TemporaryDirectory() as tmp:
        path = write_sequence(Path(tmp), "bench", n=args.scans, size_px=args.size, resolution_m=0.25,
                              poses=straight_poses(args.scans, step_m=0.6, yaw_step_rad=0.03))
        augment = BevAugment(rotate_deg=180.0, flip_lr=0.5, flip_fb=0.5)
        variants = [("RadarSegDataset", RadarSegDataset)]
        if args.compare:
            variants.append(("baseline (log10, two warps)", BaselineDataset))
        cells = [(name, cls, frames, torch.int64) for name, cls in variants for frames in (1, 3)]
        # What the int64 mask of the sample contract costs through the workers' shared memory.
        cells.append(("RadarSegDataset, uint8 mask", RadarSegDataset, 3, torch.uint8))
        best: dict[int, list[float]] = {k: [0.0, 0.0] for k in range(len(cells))}
        for _ in range(args.repeats):  # interleaved, so a busy moment of a shared machine hits all cells
            for k, (name, cls, frames, mask_dtype) in enumerate(cells):
                ds = cls([path], frames=frames, remap=REMAP, normalization={"kind": "log"}, augment=augment,
                         mask_dtype=mask_dtype)
                best[k][0] = max(best[k][0], in_process(ds, args.epochs))
                best[k][1] = max(best[k][1], through_loader(ds, args.epochs))
                ds.close()
        rows = [(name, f"ch{frames}", *best[k]) for k, (name, _, frames, _) in enumerate(cells)]
        ds = RadarSegDataset([path], frames=3, remap=REMAP, normalization={"kind": "log"})
        for mask_dtype in (torch.int64, torch.uint8):
            sample = ds[0]
            sample["mask"] = sample["mask"].to(mask_dtype)
            transport = TransportOnly(sample, len(ds))
            rate = max(through_loader(transport, args.epochs) for _ in range(args.repeats))
            rows.append((f"DataLoader transport only ({str(mask_dtype).removeprefix('torch.')} mask)", "ch3", float("nan"), rate))
        ds.close()

    print(f"# {args.size}x{args.size}, {args.scans} scans, augmentation on, log normalisation, "
          f"torch/cv2 threads 1, best of {args.repeats}")
    print("| variant | input | in-process samples/s | DataLoader(num_workers=1) samples/s |")
    print("|---|---|---:|---:|")
    for name, inp, a, b in rows:
        print(f"| {name} | {inp} | {'-' if a != a else f'{a:.0f}'} | {b:.0f} |")


if __name__ == "__main__":
    main()
