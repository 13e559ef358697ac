"""The row-normalised confusion-matrix figures of the ROSS paper (Fig. 6), and writing a figure as a PNG."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ross.analysis.metrics import as_matrix
from ross.analysis.names import row_label
from ross.fileio import atomic_path, make_dir


def row_normalise(confusion: np.ndarray) -> np.ndarray:
    """Each row ``confusion[true, :]`` divided by its sum (a row without pixels stays 0)."""
    m = as_matrix(confusion)
    rows = m.sum(1, keepdims=True)
    return np.divide(m, rows, out=np.zeros_like(m), where=rows > 0)


def save_png(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` as a PNG to ``path`` atomically (parent folders created); returns the path."""
    path = Path(path)
    make_dir(path.parent, "figure folder")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    return path


def draw_confusion(ax, norm: np.ndarray, class_names: Sequence[str], rotation: int = 30) -> Any:
    """A row-normalised matrix on ``ax``: true rows, predicted columns, % in each cell."""
    k = len(class_names)
    im = ax.imshow(norm, cmap="Blues", vmin=0.0, vmax=1.0)
    ax.set_xticks(range(k), labels=list(class_names), rotation=rotation, ha="right")
    ax.set_yticks(range(k), labels=list(class_names))
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    for i in range(k):
        for j in range(k):
            ax.text(j, i, f"{100 * norm[i, j]:.1f}%", ha="center", va="center",
                    color="white" if norm[i, j] > 0.5 else "black")
    return im


def plot_confusion(confusion: np.ndarray, class_names: Sequence[str], path: str | Path,
                   title: str | None = None) -> Path:
    """Write the row-normalised matrix (true rows, predicted columns, % in each cell) to ``path``."""
    k = len(class_names)
    fig = Figure(figsize=(1.4 * k + 2.2, 1.2 * k + 1.6), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    im = draw_confusion(ax, row_normalise(confusion), class_names)
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return save_png(fig, path)


#: the paper's Fig. 6 layout: ch1 configurations on the top row, ch3 on the bottom
FIG6_GRID = (("ch1cls3", "ch1cls2_1", "ch1cls2_2"), ("ch3cls3", "ch3cls2_1", "ch3cls2_2"))


def confusion_grid_figure(docs: Sequence[dict]) -> Figure:
    """The paper's Fig. 6: the row-normalised confusion matrices (true rows, predicted columns,
    % per cell) of the six configurations of :data:`FIG6_GRID`, taken from ``results.json``
    documents ``docs`` by ``experiment``; a missing one leaves an empty titled panel."""
    by_name = {str(d["experiment"]): d for d in docs}
    fig = Figure(figsize=(14, 9), dpi=110)
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(FIG6_GRID), len(FIG6_GRID[0]))
    for row, names in zip(axes, FIG6_GRID):
        for ax, name in zip(row, names):
            doc = by_name.get(name)
            if doc is None:
                ax.set_title(f"{row_label(name)} (no results)")
                ax.set_xticks([])
                ax.set_yticks([])
                continue
            norm = row_normalise(np.asarray(doc["confusion_matrix"], dtype=np.float64))
            draw_confusion(ax, norm, list(doc["classes"]), rotation=20)
            ax.set_title(row_label(name))
    fig.tight_layout()
    return fig


def plot_confusion_grid(docs: Sequence[dict], path: str | Path) -> Path:
    """Write :func:`confusion_grid_figure` of ``docs`` as a PNG to ``path`` (atomically)."""
    return save_png(confusion_grid_figure(docs), path)
