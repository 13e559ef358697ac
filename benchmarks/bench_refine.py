"""Label refinement against the twin's truth (issue 16): per-class IoU, mIoU and coverage.

    python benchmarks/bench_refine.py --eval DIR [DIR ...] [--fit DIR ...] [--save-model FILE]
        [--model FILE] [--methods none,consistency,learned] [--age-bins 0.5,2,8]

``--fit``: train the learned refiner on every ``*.h5`` (with ``/truth``) of these folders first
(``--steps``, ``--seed``) and save it (``--save-model``); else ``--model`` (a .pt or a shipped
name). Each ``--eval`` folder (sequence files with ``/truth``, from ``ross labels``) is refined by
each method into a temporary copy (the same code as the ``refine=`` stage of ``ross labels``) and
scored in the cls3 merge on valid pixels (``labels_report.json``'s definitions). Files with
``/age`` are also scored per age bin (seconds between the scan and the LIDAR's sight of a
pixel): coverage share and mIoU of the pixels the current sweeps saw and of those the map
brought from earlier or later.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from ross.datasets.labelgen.fidelity import CLS3_GROUPS, CLS3_NAMES, confusion, scores
from ross.datasets.labelgen.refine import refine_file
from ross.taxonomy import build_remap

REMAP = build_remap(CLS3_NAMES, CLS3_GROUPS)
CONFIGS = {"none": {"kind": "none"},
           "consistency": {"kind": "consistency", "cell_m": 0.125, "min_votes": 8, "min_share": 0.75}}


def score_files(files: list[Path], age_edges: list[float] | None = None) -> dict[str, dict]:
    """``{"all": scores, "age <= a": ..., ...}`` of sequence files against their truth (cls3)."""
    bins = ["all"]
    if age_edges:
        lo = [0.0, *age_edges]
        bins += [f"age {a:g}-{b:g} s" for a, b in zip(lo[:-1], age_edges)] + [f"age > {age_edges[-1]:g} s"]
    M = {b: np.zeros((3, 4), np.int64) for b in bins}
    cov = {b: 0 for b in bins}
    truth_px = 0
    for p in files:
        with h5py.File(p, "r") as f:
            has_age = "age" in f and age_edges
            for i in range(f["label"].shape[0]):
                label, truth, valid = f["label"][i], f["truth"][i], f["valid"][i]
                m, c, t = confusion(label, truth, valid, REMAP, 3)
                M["all"] += m
                cov["all"] += c
                truth_px += t
                if has_age:
                    age = f["age"][i].astype(np.float32)
                    which = np.digitize(np.nan_to_num(age, nan=np.inf), age_edges, right=True)
                    for k, b in enumerate(bins[1:]):
                        m, c, _ = confusion(label, truth, valid & (which == k), REMAP, 3)
                        M[b] += m
                        cov[b] += c
    out = {}
    for b in bins:
        if cov[b] == 0:
            continue
        s = scores(M[b], CLS3_NAMES, cov[b], truth_px)
        out[b] = {"iou": s["iou"], "miou": s["miou"], "coverage": s["coverage"], "pixels": cov[b]}
    return out


def row(name: str, s: dict) -> str:
    iou = " | ".join(f"{s['iou'][c]:.3f}" for c in CLS3_NAMES)
    return f"| {name} | {iou} | **{s['miou']:.3f}** | {s['coverage']:.3f} |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--eval", type=Path, nargs="+", required=True)
    ap.add_argument("--fit", type=Path, nargs="*", default=[])
    ap.add_argument("--save-model", type=Path, default=None)
    ap.add_argument("--model", default="twin_trail")
    ap.add_argument("--methods", default="none,consistency,learned")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--age-bins", default="0.5,2,8")
    args = ap.parse_args()
    model = args.model
    if args.fit:
        import torch

        from ross.datasets.labelgen.refine.learned import fit_refiner, save_refiner

        torch.set_num_threads(1)
        files = sorted(p for d in args.fit for p in d.glob("*.h5"))
        t = time.perf_counter()
        net = fit_refiner(files, steps=args.steps, seed=args.seed,
                          log=lambda s: print(f"  fit {s} ({time.perf_counter() - t:.0f} s)", flush=True))
        model = str(args.save_model or Path(tempfile.mkdtemp()) / "refiner.pt")
        save_refiner(net, model, about=f"bench_refine.py --fit {' '.join(map(str, args.fit))} --steps {args.steps} "
                                       f"--seed {args.seed}: {len(files)} files")
        print(f"fitted on {len(files)} files in {time.perf_counter() - t:.0f} s -> {model}")
    configs = dict(CONFIGS, learned={"kind": "learned", "model": model})
    edges = [float(v) for v in args.age_bins.split(",")] if args.age_bins else None
    for folder in args.eval:
        files = sorted(folder.glob("*.h5"))
        print(f"\n{folder} ({len(files)} files)\n")
        print("| method | IoU ground | IoU bushes | IoU obstacles | mIoU | coverage |\n|---|---:|---:|---:|---:|---:|")
        with tempfile.TemporaryDirectory() as tmp:
            for method in args.methods.split(","):
                t = time.perf_counter()
                if method == "none":
                    out = files
                else:
                    out = [Path(tmp) / f"{method}_{p.name}" for p in files]
                    for p, q in zip(files, out):
                        refine_file(p, q, configs[method])
                s = score_files(out, edges if method == "none" else None)
                print(row(f"{method} ({time.perf_counter() - t:.0f} s)", s["all"]), flush=True)
                if method == "none" and len(s) > 1:
                    for b, v in s.items():
                        if b != "all":
                            share = v["pixels"] / s["all"]["pixels"]
                            print(row(f"  {b}: {share:.1%} of valid px", v))
                for q in out:
                    if q not in files:
                        q.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
