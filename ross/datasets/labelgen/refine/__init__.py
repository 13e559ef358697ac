"""Label refinement: a stage after projection that corrects transferred labels (``refine=<kind>``).

The projected labels are wrong where the LIDAR and the radar see different things. A refiner
rewrites a sequence's labels once all its scans are projected, before the file is renamed into
place, so a killed run still leaves nothing. It changes labels on valid pixels only: coverage
stays what the projection gave. Kinds (one module each, registered with :func:`register_refiner`):

* ``none`` (default): the projected labels as they are.
* ``consistency`` (:mod:`.consistency`): the labels of a world cell voted across the scans that
  see it.
* ``learned`` (:mod:`.learned`): a small CNN that reads the projected labels and the radar image
  and was trained on twin sequences with truth.

A refiner sees one sequence as :class:`ScanLabels`, first all of them (:meth:`Refiner.observe`,
for refiners that need the whole sequence), then each again to be rewritten (:meth:`Refiner.refine`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from ross.errors import RossConfigError


@dataclass
class ScanLabels:
    """One scan of a sequence file as a refiner sees it.

    Attributes:
        label: ``(H, W) uint8`` RELLIS ids (0 where not valid).
        valid: ``(H, W) bool`` pixels the projection labelled.
        radar: ``(H, W) uint16`` Cartesian radar power.
        pose: ``(4, 4)`` float64 ``T_world_radar``.
        resolution_m: grid resolution (m per pixel).
    """

    label: np.ndarray
    valid: np.ndarray
    radar: np.ndarray
    pose: np.ndarray
    resolution_m: float


class Refiner:
    """Base refiner: the identity. ``needs_sequence`` refiners get every scan through :meth:`observe` first."""

    needs_sequence = False

    def observe(self, scan: ScanLabels) -> None:
        """See one scan (first pass, in order); only called when ``needs_sequence``."""

    def refine(self, scan: ScanLabels) -> np.ndarray:
        """``(H, W) uint8`` refined RELLIS ids of ``scan``; equal to ``scan.label`` where not valid."""
        return scan.label


#: kind -> (module that registers it, for lazy import)
_MODULES = {"consistency": "ross.datasets.labelgen.refine.consistency",
            "learned": "ross.datasets.labelgen.refine.learned"}
#: kind -> factory ``(cfg) -> Refiner``
REFINERS: dict[str, Callable[[Mapping[str, Any]], Refiner]] = {"none": lambda cfg: Refiner()}


def register_refiner(kind: str) -> Callable[[Callable[[Mapping[str, Any]], Refiner]], Callable[[Mapping[str, Any]], Refiner]]:
    """Register ``factory(cfg) -> Refiner`` as ``refine.kind=<kind>``."""
    def add(factory: Callable[[Mapping[str, Any]], Refiner]) -> Callable[[Mapping[str, Any]], Refiner]:
        if kind in REFINERS:
            raise ValueError(f"refiner {kind!r} is registered twice")
        REFINERS[kind] = factory
        return factory
    return add


def make_refiner(cfg: Mapping[str, Any] | None) -> Refiner:
    """The refiner of a ``refine`` config node (None or ``kind: none``: the identity)."""
    cfg = dict(cfg or {})
    kind = str(cfg.get("kind", "none"))
    if kind not in REFINERS and kind in _MODULES:
        importlib.import_module(_MODULES[kind])
    if kind not in REFINERS:
        raise RossConfigError(f"refine.kind={kind!r}; expected one of {', '.join(sorted(set(REFINERS) | set(_MODULES)))}")
    return REFINERS[kind](cfg)


def is_identity(cfg: Mapping[str, Any] | None) -> bool:
    """True when ``cfg`` selects no refinement."""
    return str(dict(cfg or {}).get("kind", "none")) == "none"


def _scans(f: h5py.File) -> Iterator[ScanLabels]:
    res = float(f.attrs["resolution_m"])
    label, valid, radar, pose = f["label"], f["valid"], f["radar"], f["pose"]
    for i in range(label.shape[0]):
        yield ScanLabels(label[i], valid[i], radar[i], pose[i], res)


def refine_open_file(f: h5py.File, refiner: Refiner) -> int:
    """Rewrite ``/label`` of an open, writable sequence file with ``refiner``; the pixels changed."""
    if refiner.needs_sequence:
        for scan in _scans(f):
            refiner.observe(scan)
    changed = 0
    for i, scan in enumerate(_scans(f)):
        new = np.where(scan.valid, refiner.refine(scan), 0).astype(np.uint8)
        changed += int(np.count_nonzero(new != scan.label))
        f["label"][i] = new
    return changed


def refine_file(src: str | Path, dst: str | Path, cfg: Mapping[str, Any] | Refiner) -> int:
    """Write a refined copy of the sequence file ``src`` to ``dst`` (atomic); the pixels changed.

    The copy's ``config`` attribute records the refinement under ``refine``."""
    import json
    import shutil

    from ross.fileio import atomic_path

    refiner = cfg if isinstance(cfg, Refiner) else make_refiner(cfg)
    with atomic_path(Path(dst)) as tmp:
        shutil.copyfile(src, tmp)
        with h5py.File(tmp, "r+") as f:
            changed = refine_open_file(f, refiner)
            config = json.loads(f.attrs.get("config", "{}"))
            config.setdefault("labelgen", {})["refine"] = {} if isinstance(cfg, Refiner) else dict(cfg)
            f.attrs["config"] = json.dumps(config, sort_keys=True, default=str)
    return changed
