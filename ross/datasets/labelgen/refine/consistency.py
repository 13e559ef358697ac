"""``refine=consistency``: the labels of a world cell voted across the scans that see it.

Each valid pixel of each scan casts its label for the world cell under its centre (the radar's
xy plane moved by the scan's pose, cells of ``cell_m``); a pixel then takes its cell's most
frequent label when the cell has at least ``min_votes`` votes and that label at least
``min_share`` of them. What it assumes: a place's class does not depend on where it is seen
from, so an error that comes and goes with the pose (a pose or calibration error, a voxel that
falls into the neighbouring pixel from some poses) is outvoted by the scans that got it right.
Where the class truly depends on the pose (what the radar's vertical beam reaches changes with
range) it votes the majority view.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ross.datasets.labelgen.refine import Refiner, ScanLabels, register_refiner
from ross.datasets.labelgen.voxel_keys import ID_TO_INDEX, INDEX_TO_ID, LABEL_BITS
from ross.errors import RossConfigError
from ross.sensors.navtech import grid_coordinates

_CELL_BITS = 27
_CELL_OFF = 1 << (_CELL_BITS - 1)  # cell indices offset to be non-negative (±6.7e7 cells)


def world_cells(pose: np.ndarray, size_px: int, resolution_m: float, cell_m: float) -> np.ndarray:
    """``(H, W)`` int64 key of the world cell under each pixel centre of a scan at ``pose`` (T_world_radar)."""
    gx, gy = grid_coordinates(size_px, resolution_m)
    wx = pose[0, 0] * gx + pose[0, 1] * gy + pose[0, 3]
    wy = pose[1, 0] * gx + pose[1, 1] * gy + pose[1, 3]
    return cell_keys(np.floor(wx / cell_m).astype(np.int64), np.floor(wy / cell_m).astype(np.int64))


def cell_keys(cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """int64 keys of world cells ``(cx, cy)`` (cell indices)."""
    return ((np.asarray(cx, np.int64) + _CELL_OFF) << _CELL_BITS) | (np.asarray(cy, np.int64) + _CELL_OFF)


class CellVote:
    """Label counts per world cell, merged scan by scan (memory ~ distinct (cell, label) pairs)."""

    def __init__(self) -> None:
        self._keys: list[np.ndarray] = []
        self._counts: list[np.ndarray] = []
        self._pending = 0
        self._distinct = 0
        self.cells = np.zeros(0, np.int64)
        self.winner = np.zeros(0, np.uint8)
        self.share = np.zeros(0, np.float32)
        self.votes = np.zeros(0, np.int64)

    def add(self, cells: np.ndarray, labels: np.ndarray) -> None:
        """Count one vote of RELLIS id ``labels[i]`` for cell ``cells[i]`` (label 0 never votes)."""
        li = ID_TO_INDEX[np.asarray(labels, np.uint8)].astype(np.int64)
        ok = (li != 0) & (li != 255)
        keys, counts = np.unique((np.asarray(cells, np.int64)[ok] << LABEL_BITS) | li[ok], return_counts=True)
        self._keys.append(keys)
        self._counts.append(counts)
        self._pending += len(keys)
        if self._pending > max(1 << 21, 2 * self._distinct):
            self._compact()

    def _compact(self) -> None:
        keys, counts = np.concatenate(self._keys or [np.zeros(0, np.int64)]), np.concatenate(
            self._counts or [np.zeros(0, np.int64)])
        order = np.argsort(keys, kind="stable")
        keys, counts = keys[order], counts[order]
        starts = np.flatnonzero(np.r_[True, keys[1:] != keys[:-1]]) if len(keys) else np.zeros(0, np.int64)
        self._keys, self._counts = [keys[starts]], [np.add.reduceat(counts, starts) if len(keys) else counts]
        self._distinct = self._pending = len(starts)

    def finish(self) -> None:
        """Decide each cell: its most frequent label (ties: the smallest RELLIS id), share and votes."""
        self._compact()
        keys, counts = self._keys[0], self._counts[0]
        cell = keys >> LABEL_BITS
        order = np.lexsort((keys & ((1 << LABEL_BITS) - 1), -counts, cell))  # per cell: most votes first
        cell, counts, li = cell[order], counts[order], (keys & ((1 << LABEL_BITS) - 1))[order]
        starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]]) if len(cell) else np.zeros(0, np.int64)
        self.cells = cell[starts]
        self.winner = INDEX_TO_ID[li[starts]]
        self.votes = np.add.reduceat(counts, starts) if len(cell) else np.zeros(0, np.int64)
        self.share = (counts[starts] / np.maximum(self.votes, 1)).astype(np.float32)

    def lookup(self, cells: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(winner RELLIS id, share, votes)`` of each of ``cells``; votes 0 for a cell never voted for."""
        at = np.clip(np.searchsorted(self.cells, cells), 0, max(len(self.cells) - 1, 0))
        if len(self.cells) == 0:
            z = np.zeros(np.shape(cells))
            return z.astype(np.uint8), z.astype(np.float32), z.astype(np.int64)
        hit = self.cells[at] == cells
        return (np.where(hit, self.winner[at], 0).astype(np.uint8), np.where(hit, self.share[at], 0.0),
                np.where(hit, self.votes[at], 0))


class ConsistencyRefiner(Refiner):
    """See the module docstring; ``cell_m=None`` is the grid's resolution."""

    needs_sequence = True

    def __init__(self, cell_m: float | None = None, min_votes: int = 3, min_share: float = 0.5) -> None:
        if cell_m is not None and not cell_m > 0:
            raise RossConfigError(f"refine.cell_m={cell_m}; expected a positive length (m) or null")
        if int(min_votes) < 1:
            raise RossConfigError(f"refine.min_votes={min_votes}; expected >= 1")
        if not 0.0 <= float(min_share) <= 1.0:
            raise RossConfigError(f"refine.min_share={min_share}; expected a share in [0, 1]")
        self.cell_m, self.min_votes, self.min_share = cell_m, int(min_votes), float(min_share)
        self.vote = CellVote()
        self._finished = False

    def _cells(self, scan: ScanLabels) -> np.ndarray:
        return world_cells(scan.pose, scan.label.shape[0], scan.resolution_m, self.cell_m or scan.resolution_m)

    def observe(self, scan: ScanLabels) -> None:
        cells = self._cells(scan)
        self.vote.add(cells[scan.valid], scan.label[scan.valid])

    def refine(self, scan: ScanLabels) -> np.ndarray:
        if not self._finished:
            self.vote.finish()
            self._finished = True
        cells = self._cells(scan)[scan.valid]
        winner, share, votes = self.vote.lookup(cells)
        take = (votes >= self.min_votes) & (share >= self.min_share) & (winner != 0)
        out = scan.label.copy()
        out[scan.valid] = np.where(take, winner, scan.label[scan.valid])
        return out


@register_refiner("consistency")
def consistency(cfg: Mapping[str, Any]) -> Refiner:
    """``refine=consistency`` (conf/labels/refine/consistency.yaml)."""
    return ConsistencyRefiner(cfg.get("cell_m"), int(cfg.get("min_votes", 3)), float(cfg.get("min_share", 0.5)))
