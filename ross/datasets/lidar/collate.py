"""Batching variable-size point clouds: concatenate and tag each point with its scan's index."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch


def random_subset(n: int, max_points: int | None, rng: np.random.Generator) -> np.ndarray | None:
    """Sorted indices of a random subset of ``max_points`` of ``n`` points; None when none is dropped."""
    if max_points is None or n <= max_points:
        return None
    return np.sort(rng.choice(n, size=int(max_points), replace=False))


def collate_sweeps(samples: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Batch of scans for a point model ``forward(points (N, 4), batch (N,)) -> (N, K)``.

    Returns ``points (ΣN, 4) float32``, ``labels (ΣN,) int64``, ``batch (ΣN,) int64`` (scan index
    in the batch, non-decreasing), ``counts (B,) int64`` points per scan, and ``sequence`` /
    ``index`` lists.
    """
    counts = torch.tensor([len(s["points"]) for s in samples], dtype=torch.int64)
    return {
        "points": torch.cat([s["points"] for s in samples]),
        "labels": torch.cat([s["labels"] for s in samples]),
        "batch": torch.repeat_interleave(torch.arange(len(samples), dtype=torch.int64), counts),
        "counts": counts,
        "sequence": [s["sequence"] for s in samples],
        "index": [s["index"] for s in samples],
    }
