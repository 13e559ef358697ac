"""The non-learnt baselines of the ROSS paper's evaluation, scored exactly like a model.

Every baseline looks only at the Cartesian radar power of the current scan, is fitted on the
training split (maximising its mIoU, DESIGN §6) and scored by one dataset-level confusion
matrix on the evaluation split:

* ``majority``: the most frequent training class, predicted everywhere;
* ``threshold``: ``K - 1`` power thresholds ``t_1 < ... < t_{K-1}`` (K = 2 or 3) cut the power
  axis into K intervals (interval m holds ``t_m <= power < t_{m+1}``, ``t_0 = 0``,
  ``t_K = 65536``), each predicting one class, under the best of the K! assignments;
* ``cfar``: a CA or OS CFAR detector (:mod:`ross.analysis.cfar`): where it fires, the class
  holding the paper's obstacles; elsewhere, the class holding ground.

The searches are exact over their grids and never touch a pixel twice per candidate: a
confusion matrix for any threshold (or CFAR offset) is a difference of per-class cumulative
counts of the power (or of ``power - level``).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ross.analysis.cfar import KINDS, CfarParams, clutter_level, detect, margin
from ross.analysis.splitdata import NUM_POWER, class_histograms, confusion, iter_scans, split_files
from ross.errors import RossConfigError
from ross.taxonomy import GROUND, OBSTACLES, build_remap

METHODS = ("majority", "threshold", "cfar")

#: CFAR grid searched on the training split (pixels; OS percentiles in 0..100)
CA_GUARDS_PX, CA_TRAINS_PX = (0, 1, 2, 3), (2, 4, 8)
OS_GUARDS_PX, OS_TRAINS_PX = (0, 1, 2), (2, 4)  # an OS ring costs ~its size: kept small
OS_PERCENTILES = (50.0, 75.0, 90.0)
#: CFAR parameters are tuned on at most this many training scans, evenly spaced
CFAR_TRAIN_SCANS = 32
#: quantile candidates per threshold for K = 3 (then refined on a finer grid around the best pair)
THRESHOLD_CANDIDATES = 512

#: CFAR offsets searched: every multiple of this many power units in -65536 .. 65535
OFFSET_STEP = 16
_HALF_BINS = NUM_POWER // OFFSET_STEP


@dataclass
class BaselineResult:
    """A fitted baseline: the eval confusion ``M[true, pred]`` (K, K) and the chosen parameters."""

    experiment: str
    confusion: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)


# ------------------------------------------------------------------------------------ metric grids


def miou_grid(pred_counts: np.ndarray) -> np.ndarray:
    """mIoU of many confusion matrices at once: ``pred_counts (K, K, *grid)`` -> ``(*grid)``.

    ``pred_counts[k, c, ...]`` counts pixels of true class k predicted c. IoU per class as in
    DESIGN §6; classes whose denominator is zero are left out of the mean (NaN if none is left).
    """
    m = np.asarray(pred_counts, dtype=np.float64)
    k = m.shape[0]
    tp = m[np.arange(k), np.arange(k)]
    den = m.sum(1) + m.sum(0) - tp
    present = den > 0
    iou = np.divide(tp, den, out=np.zeros_like(tp), where=present)
    n = present.sum(0)
    return np.divide(iou.sum(0), n, out=np.full(n.shape, np.nan), where=n > 0)


def _best(score: np.ndarray) -> tuple[int, ...]:
    """Index of the largest finite score. Ties: on a 1-D grid the middle of the first run of
    equal best scores (a threshold or offset centred in the gap it found), else the first."""
    s = np.where(np.isfinite(score), score, -np.inf)
    i = int(np.argmax(s))
    if s.ndim == 1:
        differ = np.flatnonzero(s[i:] != s[i])
        run = int(differ[0]) if differ.size else s.size - i
        return (i + (run - 1) // 2,)
    return tuple(int(j) for j in np.unravel_index(i, s.shape))


# ---------------------------------------------------------------------------------------- majority


def fit_majority(train_counts: np.ndarray) -> int:
    """The training id with the most training pixels (``train_counts (K,)``; the first of ties)."""
    return int(np.argmax(train_counts))


def majority_confusion(eval_counts: np.ndarray, cls: int) -> np.ndarray:
    """``(K, K)``: every pixel predicted ``cls`` (``eval_counts (K,)`` pixels per true class)."""
    k = len(eval_counts)
    m = np.zeros((k, k), dtype=np.int64)
    m[:, cls] = eval_counts
    return m


# --------------------------------------------------------------------------------------- threshold


@dataclass(frozen=True)
class ThresholdParams:
    """``thresholds`` (K - 1 powers, increasing) and ``order[m]``: the class of power interval m."""

    thresholds: tuple[int, ...]
    order: tuple[int, ...]
    train_miou: float


def cumulative(hist: np.ndarray) -> np.ndarray:
    """``(K, 65537)``: ``C[k, t]`` = pixels of class k with power ``< t`` (t = 0 .. 65536)."""
    hist = np.asarray(hist, dtype=np.int64)
    c = np.zeros((hist.shape[0], hist.shape[1] + 1), dtype=np.int64)
    np.cumsum(hist, axis=1, out=c[:, 1:])
    return c


def quantile_candidates(cum: np.ndarray, n: int) -> np.ndarray:
    """Up to ``n`` distinct thresholds splitting the pooled pixels into equal shares, plus 0 and 65536."""
    pooled = cum.sum(0)
    t = np.searchsorted(pooled, np.linspace(0.0, 1.0, n) * pooled[-1], side="left")
    return np.unique(np.concatenate([[0, NUM_POWER], t]))


def _interval_counts(cum: np.ndarray, cands: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Pixels per (interval, class) for every threshold combination of ``cands`` (one array each).

    Returns K arrays ``(K, n_1, ..., n_{K-1})``: interval m's count of each true class.
    """
    dims = len(cands)
    total = cum[:, -1].reshape((-1,) + (1,) * dims)
    edges = []
    for d, c in enumerate(cands):
        shape = [1] * dims
        shape[d] = len(c)
        edges.append(cum[:, c].reshape((-1, *shape)))
    bounds = [np.zeros_like(total)] + edges + [total]
    return [bounds[m + 1] - bounds[m] for m in range(dims + 1)]


def _assignment_miou(counts: list[np.ndarray], order: Sequence[int]) -> np.ndarray:
    """mIoU grid when interval m predicts class ``order[m]``."""
    k = len(counts)
    pred = np.zeros((k, k) + np.broadcast_shapes(*(c.shape[1:] for c in counts)))
    for m, cls in enumerate(order):
        pred[:, cls] = counts[m]
    return miou_grid(pred)


def _search(cum: np.ndarray, cands: Sequence[np.ndarray]) -> tuple[float, tuple[int, ...], tuple[int, ...]]:
    """Best ``(miou, thresholds, order)`` over the grid ``cands`` (increasing thresholds only)."""
    counts = _interval_counts(cum, cands)
    k, dims = len(counts), len(cands)
    axes = [c.reshape([-1 if i == d else 1 for i in range(dims)]) for d, c in enumerate(cands)]
    increasing = np.ones((), dtype=bool)
    for a, b in zip(axes[:-1], axes[1:]):
        increasing = increasing & (a < b)
    best: tuple[float, tuple[int, ...], tuple[int, ...]] = (-np.inf, (), ())
    for order in itertools.permutations(range(k)):
        score = np.where(increasing, _assignment_miou(counts, order), -np.inf)
        idx = _best(score)
        if score[idx] > best[0]:
            best = (float(score[idx]), tuple(int(c[i]) for c, i in zip(cands, idx)), order)
    return best


def fit_threshold(train_hist: np.ndarray, candidates: int = THRESHOLD_CANDIDATES) -> ThresholdParams:
    """The thresholds and class order maximising training mIoU, from ``train_hist (K, 65536)``.

    K = 2: exact over every threshold 0..65536. K = 3: over ``candidates`` quantile thresholds
    of the pooled training power, then over a grid of at most ``candidates`` values between
    the neighbours of each chosen threshold.
    """
    k = train_hist.shape[0]
    if k not in (2, 3):
        raise RossConfigError(f"the threshold baseline handles 2 or 3 classes, got {k}")
    cum = cumulative(train_hist)
    if k == 2:
        miou, t, order = _search(cum, [np.arange(NUM_POWER + 1)])
        return ThresholdParams(t, order, miou)
    coarse = quantile_candidates(cum, candidates)
    _, t, _ = _search(cum, [coarse, coarse])
    fine = []
    for ti in t:
        i = int(np.searchsorted(coarse, ti))
        lo, hi = coarse[max(i - 1, 0)], coarse[min(i + 1, len(coarse) - 1)]
        grid = np.round(np.linspace(lo, hi, min(candidates, hi - lo + 1))).astype(np.int64)
        fine.append(np.unique(np.concatenate([grid, [ti]])))
    miou, t, order = _search(cum, fine)
    return ThresholdParams(t, order, miou)


def threshold_confusion(hist: np.ndarray, params: ThresholdParams) -> np.ndarray:
    """``(K, K)`` confusion of the threshold rule ``params`` on pixels of histogram ``hist (K, 65536)``."""
    counts = _interval_counts(cumulative(hist), [np.array([t]) for t in params.thresholds])
    k = hist.shape[0]
    m = np.zeros((k, k), dtype=np.int64)
    for interval, cls in enumerate(params.order):
        m[:, cls] = counts[interval].reshape(k)
    return m


def threshold_predict(power: np.ndarray, params: ThresholdParams) -> np.ndarray:
    """``(H, W) uint8`` training id of each pixel of ``power`` under the threshold rule."""
    interval = np.searchsorted(np.asarray(params.thresholds), power, side="right")
    return np.asarray(params.order, dtype=np.uint8)[interval]


# -------------------------------------------------------------------------------------------- CFAR


def detection_classes(names: Sequence[str], groups: Mapping[str, Sequence[str]]) -> tuple[int, int]:
    """``(fire, rest)``: the training ids holding the paper's obstacles and its ground."""
    def holder(members: Sequence[str], what: str) -> int:
        for i, name in enumerate(names):
            if set(members) <= set(groups[name]):
                return i
        raise RossConfigError(f"no class of {list(names)} holds all of the paper's {what} {list(members)}")

    fire, rest = holder(OBSTACLES, "obstacles"), holder(GROUND, "ground")
    if fire == rest:
        raise RossConfigError(f"class {names[fire]!r} holds both ground and obstacles: CFAR cannot split it")
    return fire, rest


def cfar_grid(kind: str) -> list[tuple[int, int, float | None]]:
    """``(guard_px, train_px, percentile)`` combinations searched for ``kind``."""
    if kind == "os":
        return list(itertools.product(OS_GUARDS_PX, OS_TRAINS_PX, OS_PERCENTILES))
    return list(itertools.product(CA_GUARDS_PX, CA_TRAINS_PX, [None]))


def _fire_pred_counts(fired: np.ndarray, total: np.ndarray, fire: int, rest: int) -> np.ndarray:
    """``(K, K, n)`` confusion counts given ``fired (K, n)`` pixels per true class and candidate."""
    k = fired.shape[0]
    pred = np.zeros((k, k, fired.shape[1]))
    pred[:, fire] = fired
    pred[:, rest] = total[:, None] - fired
    return pred


def fit_cfar(scans: Iterable[tuple[np.ndarray, np.ndarray]], num_classes: int, fire: int, rest: int,
             kind: str = "ca") -> tuple[CfarParams, float]:
    """The CFAR parameters maximising mIoU on ``scans`` (``(power, target)`` pairs), and that mIoU.

    Every combination of :func:`cfar_grid` is searched exactly over the offsets
    ``OFFSET_STEP * j``: per class, a histogram of ``j = ceil((power - level) / OFFSET_STEP) - 1``
    gives, by a reversed cumulative sum, the pixels with ``power - level > offset`` for all j.
    """
    grid = cfar_grid(kind)
    nbins = 2 * _HALF_BINS
    hists = np.zeros((len(grid), num_classes * nbins), dtype=np.int64)
    for power, target in scans:
        keep = target < num_classes
        base = target[keep].astype(np.int64) * nbins + _HALF_BINS
        for g, (guard, train, pct) in enumerate(grid):
            d = margin(power, clutter_level(power, kind, guard, train, pct))[keep]
            j = np.clip(np.ceil(d / OFFSET_STEP).astype(np.int64) - 1, -_HALF_BINS, _HALF_BINS - 1)
            hists[g] += np.bincount(base + j, minlength=hists.shape[1])
    hists = hists.reshape(len(grid), num_classes, nbins)
    best = (-np.inf, 0, 0)
    for g in range(len(grid)):
        fired = np.cumsum(hists[g, :, ::-1], axis=1)[:, ::-1]  # fired[k, j + HALF] = #(bin >= j)
        score = miou_grid(_fire_pred_counts(fired, hists[g].sum(1), fire, rest))
        (j,) = _best(score)
        if score[j] > best[0]:
            best = (float(score[j]), g, j)
    miou, g, j = best
    guard, train, pct = grid[g]
    offset = float((j - _HALF_BINS) * OFFSET_STEP)
    return CfarParams(kind=kind, guard_px=guard, train_px=train, offset=offset, percentile=pct), miou


def cfar_confusion(scans: Iterable[tuple[np.ndarray, np.ndarray]], params: CfarParams, num_classes: int,
                   fire: int, rest: int) -> np.ndarray:
    """``(K, K)`` confusion of the detector ``params`` on ``scans``: fires -> ``fire``, else ``rest``."""
    m = np.zeros((num_classes, num_classes), dtype=np.int64)
    for power, target in scans:
        pred = np.where(detect(power, params), fire, rest).astype(np.uint8)
        m += confusion(target, pred, num_classes)
    return m


# ------------------------------------------------------------------------------------------ driver


def run_baseline(method: str, data_dir: str | Path, classes: Mapping[str, Any], *, split: str = "val",
                 train_split: str = "train", cfar_kind: str = "ca",
                 cfar_train_scans: int | None = CFAR_TRAIN_SCANS, eval_target: str = "label") -> BaselineResult:
    """Fit baseline ``method`` on ``train_split`` of ``data_dir`` and score it on ``split``.

    ``classes`` is a class configuration (``name``, ``names``, ``groups``, as conf/classes).
    CFAR is tuned on at most ``cfar_train_scans`` evenly spaced training scans (None: all).
    The fit always uses the generated labels; ``eval_target="truth"`` scores against a twin
    file's ``/truth`` instead (as ``data.eval_target=truth`` does for a trained model).
    """
    if method not in METHODS:
        raise RossConfigError(f"unknown baseline {method!r}; expected one of {METHODS}")
    if method == "cfar" and cfar_kind not in KINDS:
        raise RossConfigError(f"unknown CFAR kind {cfar_kind!r}; expected one of {KINDS}")
    names, groups = list(classes["names"]), classes["groups"]
    remap, k = build_remap(names, groups), len(names)
    train_files, eval_files = split_files(data_dir, train_split), split_files(data_dir, split)
    tag = classes.get("name", "classes")
    if method == "majority":
        cls = fit_majority(class_histograms(train_files, remap, k).sum(1))
        m = majority_confusion(class_histograms(eval_files, remap, k, eval_target).sum(1), cls)
        return BaselineResult(f"majority_{tag}", m, {"class": names[cls]})
    if method == "threshold":
        p = fit_threshold(class_histograms(train_files, remap, k))
        m = threshold_confusion(class_histograms(eval_files, remap, k, eval_target), p)
        return BaselineResult(f"threshold_{tag}", m, {
            "thresholds": list(p.thresholds), "classes_by_interval": [names[c] for c in p.order],
            "rule": "interval m: t_m <= power < t_(m+1)", "train_miou": p.train_miou})
    fire, rest = detection_classes(names, groups)
    params, train_miou = fit_cfar(iter_scans(train_files, remap, cfar_train_scans), k, fire, rest, cfar_kind)
    m = cfar_confusion(iter_scans(eval_files, remap, target=eval_target), params, k, fire, rest)
    return BaselineResult(f"cfar_{cfar_kind}_{tag}", m, {
        **params.as_dict(), "fires": names[fire], "elsewhere": names[rest],
        "rule": "fires where power - level > offset", "train_miou": train_miou,
        "train_scans_max": cfar_train_scans})
