"""Fidelity of generated labels against the twin's ``/truth``: ``labels_report.json`` + overlay PNG.

Measured on *valid* pixels whose true label is not void (in the cls3 merge: ground, bushes,
obstacles; a RELLIS class outside the merge — void, water, sky — is excluded when it is the
truth and counts as a disagreement when it is the generated label). DESIGN §6 definitions:

* headline, first in every block: per-class ``iou`` and ``miou`` (their nan-mean). Ground covers
  most pixels, so a labeller that writes ground everywhere keeps a high agreement but scores
  IoU 0 on bushes and obstacles; the gates (:func:`gate_failures`) are on these.
* beside them: ``agreement`` (= aAcc, the fraction of those pixels where the generated class
  equals the true class), per-class recall (``acc``), and ``coverage`` = valid pixels / pixels
  with a non-void true label (how much of the truth the lidar labels reach).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ross.analysis.metrics import per_class_acc, per_class_iou
from ross.analysis.overlay import enlarge, radar_grey, tint
from ross.fileio import write_png, write_text
from ross.taxonomy import (
    BUSHES,
    GROUND,
    IGNORE_INDEX,
    OBSTACLES,
    build_remap,
    colour_table,
)

CLS3_NAMES = ["ground", "bushes", "obstacles"]
CLS3_GROUPS = {"ground": list(GROUND), "bushes": list(BUSHES), "obstacles": list(OBSTACLES)}


def confusion(label: np.ndarray, truth: np.ndarray, valid: np.ndarray, remap: np.ndarray, k: int) -> tuple[np.ndarray, int, int]:
    """``(M[true, gen] (k, k+1), covered, truth_pixels)``; column ``k`` = generated outside the merge."""
    t = remap[truth]
    g = remap[label]
    has_truth = t != IGNORE_INDEX
    sel = valid & has_truth
    g_sel = np.where(g[sel] == IGNORE_INDEX, k, g[sel]).astype(np.int64)
    M = np.bincount(t[sel].astype(np.int64) * (k + 1) + g_sel, minlength=k * (k + 1)).reshape(k, k + 1)
    return M, int(sel.sum()), int(has_truth.sum())


def scores(M: np.ndarray, names: Sequence[str], covered: int, truth_pixels: int) -> dict[str, Any]:
    """Agreement, per-class IoU/acc/coverage from a confusion matrix ``M[true, gen]``."""
    k = len(names)
    square = np.vstack([M, np.zeros((1, k + 1), M.dtype)])  # no truth pixel is "outside the merge"
    iou, acc = per_class_iou(square)[:k], per_class_acc(square)[:k]
    diag = np.diag(M[:, :k]).astype(np.float64)
    rows = M.sum(axis=1).astype(np.float64)
    cols = M[:, :k].sum(axis=0).astype(np.float64)
    total = M.sum()
    return {  # headline first: per-class IoU and mIoU; agreement only beside them
        "iou": {n: _f(v) for n, v in zip(names, iou)},
        "miou": _f(np.nanmean(iou)) if np.any(np.isfinite(iou)) else None,
        "agreement": float(diag.sum() / total) if total else float("nan"),
        "acc": {n: _f(v) for n, v in zip(names, acc)},
        # class shares of the scored pixels (valid, truth known): generated labels and truth
        "shares": {"generated": {n: _f(v / total) if total else None for n, v in zip(names, cols)},
                   "truth": {n: _f(v / total) if total else None for n, v in zip(names, rows)}},
        "coverage": covered / truth_pixels if truth_pixels else float("nan"),
        "pixels": int(total),
        "confusion_matrix": M.tolist(),
    }


def summary_line(block: Mapping[str, Any]) -> str:
    """One line of a scores block: per-class IoU and mIoU first, agreement and coverage beside."""
    ious = " / ".join(f"{n} {_fmt(v)}" for n, v in block["iou"].items())
    return (f"IoU {ious}, mIoU {_fmt(block['miou'])} "
            f"(agreement {_fmt(block['agreement'])}, coverage {_fmt(block['coverage'])})")


def gate_failures(block: Mapping[str, Any], min_iou: Mapping[str, float], min_miou: float) -> list[str]:
    """The gates a scores block misses (empty: it passes): each class's IoU and the mIoU.

    A class without an IoU (absent from truth and labels) fails its gate: a gate that cannot
    be measured is not met.
    """
    failures = [f"{n} IoU {_fmt(block['iou'].get(n))} < {lo}" for n, lo in min_iou.items()
                if block["iou"].get(n) is None or block["iou"][n] < lo]
    if block["miou"] is None or block["miou"] < min_miou:
        failures.append(f"mIoU {_fmt(block['miou'])} < {min_miou}")
    return failures


def _fmt(v: float | None) -> str:
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.3f}"


def _f(v: float) -> float | None:
    return None if not np.isfinite(v) else float(v)


class FidelityCounter:
    """The scores of one sequence against its ``/truth``, counted scan by scan (cls3 merge)."""

    def __init__(self) -> None:
        self.remap = build_remap(CLS3_NAMES, CLS3_GROUPS)
        k = len(CLS3_NAMES)
        self.M = np.zeros((k, k + 1), dtype=np.int64)
        self.covered = self.truth_pixels = self.exact = self.exact_n = 0

    def add(self, label: np.ndarray, truth: np.ndarray, valid: np.ndarray) -> None:
        """Count one scan's generated ``label``, ``truth`` (RELLIS ids) and ``valid`` mask."""
        m, c, t = confusion(label, truth, valid, self.remap, len(CLS3_NAMES))
        self.M += m
        self.covered += c
        self.truth_pixels += t
        sel = valid & (truth != 0)
        self.exact += int((label[sel] == truth[sel]).sum())
        self.exact_n += int(sel.sum())

    def result(self) -> dict[str, Any]:
        """The sequence's scores block (:func:`scores`, with its pixel counts and RELLIS agreement)."""
        out = scores(self.M, CLS3_NAMES, self.covered, self.truth_pixels)
        out["covered"], out["truth_pixels"] = self.covered, self.truth_pixels
        out["rellis_agreement"] = self.exact / self.exact_n if self.exact_n else None
        return out


def file_fidelity(f: h5py.File) -> dict[str, Any] | None:
    """Scores of an open sequence file (None without ``/truth``)."""
    if "truth" not in f:
        return None
    counter = FidelityCounter()
    for i in range(f["label"].shape[0]):
        counter.add(f["label"][i], f["truth"][i], f["valid"][i])
    return counter.result()


def sequence_fidelity(path: Path) -> dict[str, Any] | None:
    """Scores of one sequence file (None without ``/truth``)."""
    with h5py.File(path, "r") as f:
        return file_fidelity(f)


def write_report(out_dir: Path, names: Sequence[str], summary: Mapping[str, Any], cfg: Mapping[str, Any]) -> dict[str, Any]:
    """Write ``labels_report.json`` (and ``labels_overlay.png`` for the first sequence with truth)."""
    k = len(CLS3_NAMES)
    per_seq: dict[str, Any] = {}
    cov_num = cov_den = 0
    M = np.zeros((k, k + 1), dtype=np.int64)
    for name in names:
        path = out_dir / f"{name}.h5"
        run = (summary.get("sequences") or {}).get(name, {})
        # counted by the worker that built the file in this run, else read from the file
        s = run.get("fidelity_cls3") or (sequence_fidelity(path) if path.is_file() else None)
        entry: dict[str, Any] = {"file": path.name}
        if run:
            entry.update({key: run.get(key) for key in ("scans", "skipped_scans", "sweeps", "skipped_sweeps", "voxels",
                                                         "seconds", "odometry", "wall_s", "notices")})
        if s is not None:
            entry["fidelity_cls3"] = s
            cov_num += s["covered"]
            cov_den += s["truth_pixels"]
            M += np.asarray(s["confusion_matrix"])
        per_seq[name] = entry
    overall = scores(M, CLS3_NAMES, cov_num, cov_den) if M.sum() else None
    report = {
        "classes": CLS3_NAMES,
        "overall_cls3": overall,
        "sequences": per_seq,
        "config": {key: cfg.get(key) for key in ("source", "odometry", "lidar_labels", "projection", "accumulate",
                                                  "radar", "grid")},
    }
    first = next((n for n in names if per_seq[n].get("fidelity_cls3")), None) or (names[0] if names else None)
    if first is not None and (out_dir / f"{first}.h5").is_file():
        write_overlay(out_dir / f"{first}.h5", out_dir / "labels_overlay.png",
                      scans=int((cfg.get("report") or {}).get("overlay_scans", 3)))
    # last: the JSON marks the report complete (a run killed before it writes both again)
    write_text(out_dir / "labels_report.json", json.dumps(report, indent=2, default=str))
    return report


def write_overlay(h5_path: Path, png_path: Path, scans: int = 3) -> None:
    """PNG rows of [radar | generated labels over radar | truth | disagreement] for a few scans.

    Disagreement (cls3, valid pixels): white = agree, red = disagree, dark = not valid / void truth.
    """
    colours = colour_table()[:, ::-1]  # BGR
    remap = build_remap(CLS3_NAMES, CLS3_GROUPS)
    rows = []
    with h5py.File(h5_path, "r") as f:
        n = f["radar"].shape[0]
        for i in np.linspace(0, n - 1, min(scans, n)).round().astype(int):
            grey3 = radar_grey(f["radar"][i])
            label, valid = f["label"][i], f["valid"][i]
            panels = [grey3, tint(grey3, colours[label], valid)]
            if "truth" in f:
                truth = f["truth"][i]
                panels.append(colours[truth])
                diff = np.full(label.shape + (3,), 40, np.uint8)
                sel = valid & (remap[truth] != IGNORE_INDEX)
                agree = sel & (remap[label] == remap[truth])
                diff[agree] = 255
                diff[sel & ~agree] = (0, 0, 255)
                panels.append(diff)
            sep = np.full((label.shape[0], 4, 3), 128, np.uint8)
            row = panels[0]
            for p in panels[1:]:
                row = np.concatenate([row, sep, p], axis=1)
            rows.append(row)
    img = np.concatenate([np.concatenate([r, np.full((4, r.shape[1], 3), 128, np.uint8)], axis=0) for r in rows], axis=0)
    write_png(png_path, enlarge(img, height_px=rows[0].shape[0]))
