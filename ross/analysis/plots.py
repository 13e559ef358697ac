"""The row-normalised confusion-matrix figure of the ROSS paper (Fig. 6 style), as a PNG."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ross.analysis.metrics import as_matrix
from ross.fileio import atomic_path


def row_normalise(confusion: np.ndarray) -> np.ndarray:
    """Each row ``confusion[true, :]`` divided by its sum (a row without pixels stays 0)."""
    m = as_matrix(confusion)
    rows = m.sum(1, keepdims=True)
    return np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)


def plot_confusion(confusion: np.ndarray, class_names: Sequence[str], path: str | Path,
                   title: str | None = None) -> Path:
    """Write the row-normalised matrix (true rows, predicted columns, % in each cell) to ``path``."""
    norm = row_normalise(confusion)
    k = len(class_names)
    fig = Figure(figsize=(1.4 * k + 2.2, 1.2 * k + 1.6), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    im = ax.imshow(norm, cmap="Blues", vmin=0.0, vmax=1.0)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    ax.set_xticks(range(k), labels=list(class_names), rotation=30, ha="right")
    ax.set_yticks(range(k), labels=list(class_names))
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    for i in range(k):
        for j in range(k):
            ax.text(j, i, f"{100 * norm[i, j]:.1f}", ha="center", va="center",
                    color="white" if norm[i, j] > 0.5 else "black")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path
