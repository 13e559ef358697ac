"""``results.json``: what every evaluation writes in its run folder (DESIGN §6).

``{"experiment", "classes", "iou": {name: v}, "acc": {...}, "miou", "macc", "aacc",
"confusion_matrix", "split", "checkpoint", "config"}`` plus ``"created"`` (UTC ISO time).
Written atomically (temporary name, then rename); NaN (a class absent from the split) is
written as JSON ``null``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ross.analysis.metrics import named_metrics
from ross.errors import RossDataError
from ross.fileio import write_text

RESULTS_NAME = "results.json"
REQUIRED_KEYS = ("experiment", "classes", "iou", "acc", "miou", "macc", "aacc", "confusion_matrix", "split")


def _nan_to_none(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, dict):
        return {k: _nan_to_none(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_nan_to_none(v) for v in value]
    return value


def build_results(*, experiment: str, class_names: Sequence[str], confusion: np.ndarray | torch.Tensor,
                  split: str, checkpoint: str | None, config: dict[str, Any] | None) -> dict[str, Any]:
    """The ``results.json`` document of one evaluation."""
    doc: dict[str, Any] = {"experiment": experiment, "classes": list(class_names)}
    doc.update(named_metrics(confusion, class_names))
    doc.update(split=split, checkpoint=checkpoint, config=config or {},
               created=datetime.now(timezone.utc).isoformat(timespec="seconds"))
    return _nan_to_none(doc)


def write_results(run_dir: str | Path, doc: dict[str, Any]) -> Path:
    """Write ``doc`` as ``<run_dir>/results.json`` atomically; returns the path."""
    path = Path(run_dir) / RESULTS_NAME
    write_text(path, json.dumps(doc, indent=2, default=str) + "\n")
    return path


def read_results(path: str | Path) -> dict[str, Any]:
    """Load one ``results.json``; a clear error for unreadable JSON or missing keys."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise RossDataError(f"{path}: not a readable results.json ({e})") from None
    missing = [k for k in REQUIRED_KEYS if k not in doc] if isinstance(doc, dict) else list(REQUIRED_KEYS)
    if missing:
        raise RossDataError(f"{path}: results.json lacks the keys {missing}")
    return doc
