"""Loader throughput: RadarSegDataset samples/s for ch1 and ch3 at 512x512 with augmentation.

Writes a temporary HDF5 sequence (default 40 scans of random power and labels, a moving
radar), then for each cell measures

* ``in-process``: ``ds[i]`` over a shuffled order of every scan, one core;
* ``DataLoader(num_workers=1)``: the same through one worker process (batch 4, persistent).

Cells: the CPU path (``transform_on=cpu``: int64 masks, the contract's default, and uint8 masks,
what ``RadarSegDataModule``'s loaders use) and the device path's hand-over (``transform_on=device``:
raw uint16 scans, uint8 masks, per-channel warps; the normalisation and warps are left to
``DeviceTransform``). Three rows measure the DataLoader alone (a dataset returning one precomputed
sample): the ceiling of one worker's shared-memory transport for samples of those shapes.
A second table gives ``DeviceTransform``'s own cost per batch (default 16) on the CPU, beside the
CPU path making the same samples in-process. Goal (issue 15): >= 200 ch3 samples/s per worker.

    python benchmarks/bench_loader.py [--size 512] [--scans 40] [--epochs 3] [--compare]

``--compare`` also times a baseline variant side by side (per-pixel ``np.log10`` normalisation and
two separate warps per channel: pose, then augmentation) to show what the lookup table and the
single composed warp buy.

``--device cuda`` (a GPU machine) instead measures the feed (issue 15): DeepLabv3-ResNet50's
forward/backward/SGD step alone on a ready batch on the GPU (16x3x512x512), the data pipeline alone
(``--workers`` DataLoader workers, pinned memory, the transfer, ``DeviceTransform`` on the GPU) and
both together, in samples/s, for ``transform_on=device`` and ``cpu``. Goal: pipeline >= 90 % of the
model's throughput. ``--device cpu --size 64 --backbone mobilenet_v3_large`` runs the same code small.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from datetime import datetime
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader, RandomSampler, default_collate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from h5_fixtures import straight_poses, write_sequence

from ross.datasets.radarseg import RadarSegDataset
from ross.datasets.transforms import BevAugment, pixel_warp, planar
from ross.geometry import invert
from ross.taxonomy import BUSHES, GROUND, IGNORE_INDEX, OBSTACLES, build_remap

REMAP = build_remap(["ground", "bushes", "obstacles"], {"ground": GROUND, "bushes": BUSHES, "obstacles": OBSTACLES})
AUGMENT = BevAugment(rotate_deg=180.0, flip_lr=0.5, flip_fb=0.5)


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
                T_prev_cur = invert(planar(invert(self.poses[fi][t]) @ self.poses[fi][s]))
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


# ----------------------------------------------------------------------------- timing helpers


def sync(device: torch.device) -> None:
    """Wait for the device's queued work (a no-op on the CPU)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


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


def seconds_per_call(fn: Callable[[], object], repeats: int, device: torch.device) -> list[float]:
    """Wall seconds of each of ``repeats`` calls of ``fn`` (after one warm-up call), device synchronised."""
    fn()
    sync(device)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        sync(device)
        times.append(time.perf_counter() - start)
    return times


def rate_cell(values: list[float]) -> str:
    """``best (lo-hi)`` of repeated measurements."""
    return f"{max(values):.0f} ({min(values):.0f}–{max(values):.0f})"


def machine() -> str:
    """CPU model, cores, load average, library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    return (f"{cpu}, {os.cpu_count()} cores, load average {load}; Python {platform.python_version()}, "
            f"numpy {np.__version__}, opencv {cv2.__version__}, torch {torch.__version__}")


def dataset(path: Path, cls: type = RadarSegDataset, *, frames: int, **kw) -> RadarSegDataset:
    """The benchmark's dataset: ``log`` normalisation, rotation and both flips."""
    return cls([path], frames=frames, remap=REMAP, normalization={"kind": "log"}, augment=AUGMENT, **kw)


# ----------------------------------------------------------------------------- the CPU tables


def loader_table(path: Path, args: argparse.Namespace) -> None:
    """Samples/s in-process and through one worker for each cell, interleaved over the repeats."""
    cells: list[tuple[str, type, int, dict]] = [
        ("RadarSegDataset (cpu), int64 mask", RadarSegDataset, 1, {}),
        ("RadarSegDataset (cpu), int64 mask", RadarSegDataset, 3, {}),
        ("RadarSegDataset (cpu), uint8 mask (the data module's before)", RadarSegDataset, 3,
         {"mask_dtype": torch.uint8}),
        ("RadarSegDataset, transform_on=device: raw hand-over", RadarSegDataset, 1, {"transform_on": "device"}),
        ("RadarSegDataset, transform_on=device: raw hand-over", RadarSegDataset, 3, {"transform_on": "device"}),
    ]
    if args.compare:
        cells += [("baseline (log10, two warps)", BaselineDataset, f, {}) for f in (1, 3)]
    rates: dict[int, tuple[list[float], list[float]]] = {k: ([], []) for k in range(len(cells))}
    for _ in range(args.repeats):  # interleaved, so a busy moment of a shared machine hits all cells
        for k, (_, cls, frames, kw) in enumerate(cells):
            ds = dataset(path, cls, frames=frames, **kw)
            rates[k][0].append(in_process(ds, args.epochs))
            rates[k][1].append(through_loader(ds, args.epochs, args.batch))
            ds.close()
    rows = [(name, f"ch{frames}", rate_cell(rates[k][0]), rate_cell(rates[k][1]))
            for k, (name, _, frames, _) in enumerate(cells)]
    cpu = dataset(path, frames=3)
    dev = dataset(path, frames=3, transform_on="device")
    samples = {"float32 image + int64 mask": cpu[0], "float32 image + uint8 mask": {**cpu[0]},
               "raw: uint16 scans + uint8 mask + warps": dev[0]}
    samples["float32 image + uint8 mask"]["mask"] = cpu[0]["mask"].to(torch.uint8)
    for name, sample in samples.items():
        transport = TransportOnly(sample, len(cpu))
        got = [through_loader(transport, args.epochs, args.batch) for _ in range(args.repeats)]
        rows.append((f"DataLoader transport only ({name})", "ch3", "-", rate_cell(got)))
    cpu.close()
    dev.close()
    print(f"# {args.size}x{args.size}, {args.scans} scans, augmentation on, log normalisation, torch/cv2 threads 1, "
          f"batch {args.batch}, best (range) of {args.repeats}")
    print("| variant | input | in-process samples/s | DataLoader(num_workers=1) samples/s |")
    print("|---|---|---:|---:|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def transform_table(path: Path, args: argparse.Namespace) -> None:
    """``DeviceTransform``'s cost per batch on the CPU, beside the CPU path making the same samples."""
    n = args.transform_batch
    print(f"\n# DeviceTransform on the CPU, batch {n} at {args.size}x{args.size} (augmented), one thread, "
          f"median (range) of {args.repeats} x 3")
    print(f"| input | DeviceTransform ms/batch | raw samples, {n} in-process ms | CPU path, {n} samples "
          "in-process ms |")
    print("|---|---:|---:|---:|")
    for frames in (1, 3):
        cells = batch_costs(path, frames, n, 3 * args.repeats)
        print(f"| ch{frames} | " + " | ".join(
            f"{1e3 * statistics.median(c):.0f} ({1e3 * min(c):.0f}–{1e3 * max(c):.0f})" for c in cells) + " |")


def batch_costs(path: Path, frames: int, n: int, repeats: int) -> list[list[float]]:
    """Seconds per batch of ``n``: DeviceTransform on the CPU, making the raw samples, making the CPU path's."""
    cpu = dataset(path, frames=frames, mask_dtype=torch.uint8)
    dev = dataset(path, frames=frames, transform_on="device")
    items = [(i % len(dev), (0, 0, i)) for i in range(n)]
    batch = default_collate([dev[i] for i in items])
    transform = dev.device_transform()
    here = torch.device("cpu")
    costs = [seconds_per_call(lambda: transform(batch), repeats, here),
             seconds_per_call(lambda: default_collate([dev[i] for i in items]), repeats, here),
             seconds_per_call(lambda: default_collate([cpu[i] for i in items]), repeats, here)]
    cpu.close()
    dev.close()
    return costs


# ----------------------------------------------------------------------------- the feed check (a GPU)


def model_step(backbone: str, device: torch.device) -> Callable[[torch.Tensor, torch.Tensor], None]:
    """One forward/backward/SGD step of DeepLabv3-``backbone`` (3 channels, 3 classes) on ``device``."""
    from ross.models import deeplabv3
    from ross.tasks.radar_segmentation import segmentation_loss

    net = deeplabv3(backbone=backbone, in_channels=3, num_classes=3).to(device).train()
    optimizer = torch.optim.SGD(net.parameters(), lr=0.01, momentum=0.9)

    def step(image: torch.Tensor, mask: torch.Tensor) -> None:
        out = net(image)
        loss = segmentation_loss(out["out"] if isinstance(out, Mapping) else out, mask.long())
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    return step


def feed_rate(ds: RadarSegDataset, args: argparse.Namespace, device: torch.device,
              step: Callable[[torch.Tensor, torch.Tensor], None] | None) -> float:
    """Samples/s of ``--feed-steps`` batches: workers -> pinned transfer -> (DeviceTransform) -> ``step``."""
    pin = device.type == "cuda"
    sampler = RandomSampler(ds, replacement=True, num_samples=(args.feed_steps + 2) * args.transform_batch,
                            generator=torch.Generator().manual_seed(0))
    loader = DataLoader(ds, batch_size=args.transform_batch, sampler=sampler, num_workers=args.workers,
                        pin_memory=pin, persistent_workers=args.workers > 0, prefetch_factor=4 if args.workers else None)
    transform = ds.device_transform() if ds.transform_on == "device" else None
    batches = iter(loader)

    def one() -> None:
        batch = {k: v.to(device, non_blocking=pin) if torch.is_tensor(v) else v for k, v in next(batches).items()}
        if transform is not None:
            batch = transform(batch)
        if step is not None:
            step(batch["image"], batch["mask"])

    for _ in range(2):  # workers' start-up, cuDNN's first choices
        one()
    sync(device)
    start = time.perf_counter()
    for _ in range(args.feed_steps):
        one()
    sync(device)
    return args.feed_steps * args.transform_batch / (time.perf_counter() - start)


def feed_table(path: Path, args: argparse.Namespace) -> None:
    """Model alone, pipeline alone and both, in samples/s, on ``args.device``."""
    device = torch.device(args.device)
    torch.backends.cudnn.benchmark = True
    n, size = args.transform_batch, args.size
    step = model_step(args.backbone, device)
    g = torch.Generator().manual_seed(0)
    image = torch.randn(n, 3, size, size, generator=g).to(device)
    mask = torch.randint(0, 3, (n, size, size), generator=g).to(device)
    model = [n / t for t in seconds_per_call(lambda: step(image, mask), args.feed_steps, device)]
    model_rate = statistics.median(model)
    dev = dataset(path, frames=3, transform_on="device")
    batch = {k: v.to(device) if torch.is_tensor(v) else v
             for k, v in default_collate([dev[i % len(dev)] for i in range(n)]).items()}
    transform = dev.device_transform()
    t_transform = statistics.median(seconds_per_call(lambda: transform(batch), 20, device))
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else platform.processor() or "CPU"
    print(f"\n# feed check on {name}: DeepLabv3-{args.backbone}, batch {n}x3x{size}x{size}, {args.workers} workers, "
          f"{args.feed_steps} steps each; DeviceTransform {1e3 * t_transform:.2f} ms/batch")
    print("| what | samples/s | share of the model's |")
    print("|---|---:|---:|")
    print(f"| model alone (forward/backward/SGD on a ready batch) | {model_rate:.0f} | 100 % |")
    for mode in ("device", "cpu"):
        ds = dataset(path, frames=3, transform_on=mode, mask_dtype=torch.uint8)
        alone = feed_rate(ds, args, device, None)
        both = feed_rate(ds, args, device, step)
        print(f"| pipeline alone, transform_on={mode} | {alone:.0f} | {100 * alone / model_rate:.0f} % |")
        print(f"| pipeline + model, transform_on={mode} | {both:.0f} | {100 * both / model_rate:.0f} % |")
        ds.close()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512, help="grid size, pixels")
    ap.add_argument("--scans", type=int, default=40, help="scans in the temporary sequence")
    ap.add_argument("--epochs", type=int, default=3, help="passes over the scans per measurement")
    ap.add_argument("--repeats", type=int, default=3, help="measurements per cell")
    ap.add_argument("--batch", type=int, default=4, help="DataLoader batch of the samples/s table")
    ap.add_argument("--transform-batch", type=int, default=16, help="batch of DeviceTransform and the feed check")
    ap.add_argument("--compare", action="store_true", help="also time the naive baseline variant")
    ap.add_argument("--device", default=None, help="run the feed check on this device (cuda) instead of the tables")
    ap.add_argument("--backbone", default="resnet50", help="feed check: DeepLabv3 backbone")
    ap.add_argument("--workers", type=int, default=4, help="feed check: DataLoader workers")
    ap.add_argument("--feed-steps", type=int, default=30, help="feed check: batches per measurement")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    if args.device is None:
        torch.set_num_threads(1)
    print(f"# {datetime.now().isoformat(timespec='minutes')}; {machine()}")
    with tempfile.TemporaryDirectory() as tmp:
        path = write_sequence(Path(tmp), "bench", n=args.scans, size_px=args.size, resolution_m=0.25,
                              poses=straight_poses(args.scans, step_m=0.6, yaw_step_rad=0.03))
        if args.device is not None:
            feed_table(path, args)
        else:
            loader_table(path, args)
            transform_table(path, args)
    print(f"# load average at the end: {', '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
