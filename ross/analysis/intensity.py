"""The ROSS paper's class intensity distribution analysis (its Fig. 5), from power histograms.

Radar power (0..65535) of the counted pixels of a split is histogrammed per part of the
paper's merges (Ground, Bushes, Obstacles: :mod:`ross.taxonomy`), and the five panels are
sums of parts: (a) Ground, (b) Bushes, (c) Obstacles, (d) Obstacles+Bushes, (e) Ground+Bushes.

The statistics are pure functions of histograms (any binning):

* per panel: pixel count, percentiles (inverted CDF: the smallest power whose cumulative
  share reaches q %), the share of pixels with power in 10 000..30 000 (inclusive), mean, std;
* per pair of panels, on the histograms normalised to 1: the overlap coefficient
  ``sum(min(p, q))`` (1 identical, 0 disjoint) and the Bhattacharyya distance
  ``-ln sum(sqrt(p q))`` (0 identical, infinite for disjoint). They depend on the binning,
  so the report computes them on ``bins`` equal-width bins of the power axis.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ross.analysis.plots import save_png
from ross.analysis.splitdata import NUM_POWER, class_histograms
from ross.taxonomy import BUSHES, GROUND, OBSTACLES, build_remap

PARTS: dict[str, tuple[str, ...]] = {"ground": GROUND, "bushes": BUSHES, "obstacles": OBSTACLES}
#: panel -> (title, parts summed)
PANELS: dict[str, tuple[str, tuple[str, ...]]] = {
    "ground": ("(a) Ground", ("ground",)),
    "bushes": ("(b) Bushes", ("bushes",)),
    "obstacles": ("(c) Obstacles", ("obstacles",)),
    "obstacles+bushes": ("(d) Obstacles+Bushes", ("obstacles", "bushes")),
    "ground+bushes": ("(e) Ground+Bushes", ("ground", "bushes")),
}
PAIRS: tuple[tuple[str, str], ...] = (("ground", "bushes"), ("ground", "obstacles"), ("bushes", "obstacles"),
                                      ("ground", "obstacles+bushes"), ("ground+bushes", "obstacles"))
PERCENTILES = (1, 5, 25, 50, 75, 95, 99)
BAND = (10_000, 30_000)
DEFAULT_BINS = 256


# ------------------------------------------------------------------------------------- histograms


def part_histograms(files: Sequence[str | Path]) -> dict[str, np.ndarray]:
    """``{part: (65536,) int64}`` power histograms of the counted pixels of ``files`` per part."""
    names = list(PARTS)
    hist = class_histograms(files, build_remap(names, PARTS), len(names))
    return dict(zip(names, hist))


def panel_histograms(parts: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``{panel: histogram}``: each panel of :data:`PANELS` as the sum of its parts."""
    return {p: sum(np.asarray(parts[q], dtype=np.int64) for q in members) for p, (_, members) in PANELS.items()}


def rebin(hist: np.ndarray, bins: int) -> np.ndarray:
    """A ``(65536,)`` histogram summed into ``bins`` equal-width bins (``bins`` divides 65536)."""
    if bins <= 0 or NUM_POWER % bins:
        raise ValueError(f"bins must divide {NUM_POWER}, got {bins}")
    return np.asarray(hist).reshape(bins, -1).sum(1)


# ------------------------------------------------------------------------------------- statistics


def _normalised(hist: np.ndarray) -> np.ndarray | None:
    h = np.asarray(hist, dtype=np.float64)
    total = h.sum()
    return h / total if total > 0 else None


def percentiles(hist: np.ndarray, qs: Sequence[float] = PERCENTILES) -> dict[str, float]:
    """``{str(q): value}``: the smallest bin index whose cumulative share reaches ``q`` % (NaN if empty)."""
    cum = np.cumsum(np.asarray(hist, dtype=np.float64))
    if cum[-1] <= 0:
        return {str(q): float("nan") for q in qs}
    idx = np.searchsorted(cum, np.asarray(qs, dtype=np.float64) / 100.0 * cum[-1], side="left")
    return {str(q): float(i) for q, i in zip(qs, idx)}


def histogram_summary(hist: np.ndarray, band: tuple[int, int] = BAND) -> dict[str, Any]:
    """Count, :data:`PERCENTILES`, share in ``band`` (inclusive bin indices), mean and std of one histogram."""
    h = np.asarray(hist, dtype=np.float64)
    count = float(h.sum())
    p = _normalised(h)
    if p is None:
        nan = float("nan")
        return {"count": 0, "percentiles": percentiles(h), "share_10000_30000": nan, "mean": nan, "std": nan}
    v = np.arange(h.size, dtype=np.float64)
    mean = float((p * v).sum())
    return {
        "count": int(count),
        "percentiles": percentiles(h),
        f"share_{band[0]}_{band[1]}": float(p[band[0] : band[1] + 1].sum()),
        "mean": mean,
        "std": float(np.sqrt((p * (v - mean) ** 2).sum())),
    }


def overlap_coefficient(h1: np.ndarray, h2: np.ndarray) -> float:
    """``sum(min(p, q))`` of the two histograms normalised to 1 (NaN if one is empty)."""
    p, q = _normalised(h1), _normalised(h2)
    return float("nan") if p is None or q is None else float(np.minimum(p, q).sum())


def bhattacharyya_distance(h1: np.ndarray, h2: np.ndarray) -> float:
    """``-ln sum(sqrt(p q))`` of the two normalised histograms (inf if disjoint, NaN if one is empty)."""
    p, q = _normalised(h1), _normalised(h2)
    if p is None or q is None:
        return float("nan")
    bc = float(np.sqrt(p * q).sum())
    return float("inf") if bc <= 0 else max(0.0, -float(np.log(bc)))


def intensity_report(panels: Mapping[str, np.ndarray], bins: int = DEFAULT_BINS) -> dict[str, Any]:
    """``{"bins", "panels": {panel: summary}, "pairs": {"a vs b": {"overlap", "bhattacharyya"}}}``."""
    coarse = {k: rebin(h, bins) for k, h in panels.items()}
    out: dict[str, Any] = {"bins": bins, "bin_width": NUM_POWER // bins, "panels": {}, "pairs": {}}
    for name, (title, members) in PANELS.items():
        out["panels"][name] = {"title": title, "parts": list(members), **histogram_summary(panels[name])}
    for a, b in PAIRS:
        out["pairs"][f"{a} vs {b}"] = {"overlap": overlap_coefficient(coarse[a], coarse[b]),
                                       "bhattacharyya": bhattacharyya_distance(coarse[a], coarse[b])}
    return out


# ----------------------------------------------------------------------------------------- figure


def intensity_figure(panels: Mapping[str, np.ndarray], bins: int = DEFAULT_BINS, title: str | None = None) -> Figure:
    """The Fig. 5 figure: panels (a)-(e) as histograms on a 2 x 3 grid, the sixth overlaying
    (a)-(c) normalised; the 10 000..30 000 band shaded."""
    fig = Figure(figsize=(13, 7), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 3)
    width = NUM_POWER // bins
    edges = np.arange(bins + 1) * width
    for ax, (name, (panel_title, _)) in zip(axes.flat, PANELS.items()):
        counts = rebin(panels[name], bins)
        ax.stairs(counts, edges, fill=True, alpha=0.8)
        ax.axvspan(*BAND, color="0.85", zorder=0)
        ax.set_title(f"{panel_title} ({int(counts.sum()):,} px)")
        ax.set_xlim(0, NUM_POWER)
        ax.set_xlabel("radar power")
        ax.set_ylabel("pixels")
    ax = axes.flat[5]
    for name in ("ground", "bushes", "obstacles"):
        p = _normalised(rebin(panels[name], bins))
        if p is not None:
            ax.stairs(p, edges, label=PANELS[name][0])
    ax.axvspan(*BAND, color="0.85", zorder=0)
    ax.set_title("(a)-(c) normalised")
    ax.set_xlim(0, NUM_POWER)
    ax.set_xlabel("radar power")
    ax.set_ylabel("share of pixels")
    ax.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_intensity(panels: Mapping[str, np.ndarray], path: str | Path, bins: int = DEFAULT_BINS,
                   title: str | None = None) -> Path:
    """Write :func:`intensity_figure` as a PNG to ``path`` (atomically); returns the path."""
    return save_png(intensity_figure(panels, bins, title), path)
