"""Segmentation metrics from one dataset-level confusion matrix (DESIGN §6, as mmsegmentation).

``confusion[true, pred]`` counts pixels whose label is not the ignore index. Per class c:
``IoU_c = M_cc / (row_c + col_c - M_cc)`` and ``Acc_c = M_cc / row_c``; a class whose
denominator is zero gets NaN and is left out of ``mIoU``/``mAcc`` (nan-means);
``aAcc = trace / total``. Never average per-image scores.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch


def as_matrix(confusion: np.ndarray | torch.Tensor | Sequence[Sequence[float]]) -> np.ndarray:
    if isinstance(confusion, torch.Tensor):
        confusion = confusion.detach().cpu().numpy()
    m = np.asarray(confusion, dtype=np.float64)
    if m.ndim != 2 or m.shape[0] != m.shape[1]:
        raise ValueError(f"confusion matrix must be square (K, K), got shape {m.shape}")
    return m


def _safe_divide(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    out = np.full(num.shape, np.nan)
    np.divide(num, den, out=out, where=den > 0)
    return out


def _nanmean(values: np.ndarray) -> float:
    finite = values[~np.isnan(values)]
    return float(finite.mean()) if finite.size else float("nan")


def per_class_iou(confusion: np.ndarray | torch.Tensor) -> np.ndarray:
    """``(K,)`` IoU per class; NaN where ``row + col - diag`` is zero (class absent and never predicted)."""
    m = as_matrix(confusion)
    tp = np.diag(m)
    return _safe_divide(tp, m.sum(1) + m.sum(0) - tp)


def per_class_acc(confusion: np.ndarray | torch.Tensor) -> np.ndarray:
    """``(K,)`` accuracy (recall) per class; NaN where the class has no labelled pixel."""
    m = as_matrix(confusion)
    return _safe_divide(np.diag(m), m.sum(1))


def segmentation_metrics(confusion: np.ndarray | torch.Tensor) -> dict[str, Any]:
    """``{"iou": (K,), "acc": (K,), "miou", "macc", "aacc"}`` from ``confusion[true, pred]``."""
    m = as_matrix(confusion)
    iou, acc = per_class_iou(m), per_class_acc(m)
    total = m.sum()
    return {
        "iou": iou,
        "acc": acc,
        "miou": _nanmean(iou),
        "macc": _nanmean(acc),
        "aacc": float(np.trace(m) / total) if total > 0 else float("nan"),
    }


def named_metrics(confusion: np.ndarray | torch.Tensor, class_names: Sequence[str]) -> dict[str, Any]:
    """The metric part of ``results.json``: per-class dicts by name, means, and the matrix as lists."""
    m = as_matrix(confusion)
    if len(class_names) != m.shape[0]:
        raise ValueError(f"{len(class_names)} class names for a {m.shape[0]}x{m.shape[0]} confusion matrix")
    s = segmentation_metrics(m)
    return {
        "iou": {n: float(v) for n, v in zip(class_names, s["iou"])},
        "acc": {n: float(v) for n, v in zip(class_names, s["acc"])},
        "miou": s["miou"],
        "macc": s["macc"],
        "aacc": s["aacc"],
        "confusion_matrix": [[int(v) for v in row] for row in m],
    }
