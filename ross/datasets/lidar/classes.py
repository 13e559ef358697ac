"""Class sets for LIDAR segmentation: RELLIS-3D id -> training id lookup tables.

* ``rellis`` (the default): every RELLIS-3D class but void, one training class each, in id
  order (19 classes: dirt, grass, tree, ..., rubble); void (0) is ignored (255).
* a merged set: a ``{names, groups}`` mapping (as in ``conf/classes/*.yaml``), or the name of
  such a file (``cls3``: the paper's ground / bushes / obstacles); ungrouped ids are ignored.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ross.config import CONF_DIR
from ross.errors import RossConfigError
from ross.fileio import read_yaml
from ross.taxonomy import RELLIS3D, build_remap

#: RELLIS-3D class names in id order, void left out.
RELLIS_LIDAR_NAMES: tuple[str, ...] = tuple(name for i, (name, _) in sorted(RELLIS3D.items()) if i != 0)


def class_set(spec: str | Mapping[str, Any] | None = "rellis") -> tuple[list[str], np.ndarray]:
    """``(names, remap)``: training class names and the ``(256,) uint8`` RELLIS id -> training id table."""
    if spec is None or spec == "rellis":
        names = list(RELLIS_LIDAR_NAMES)
        return names, build_remap(names, {n: [n] for n in names})
    if isinstance(spec, str):
        path = CONF_DIR / "classes" / f"{spec}.yaml"
        if not path.is_file():
            known = ["rellis", *sorted(p.stem for p in (CONF_DIR / "classes").glob("*.yaml"))]
            raise RossConfigError(
                f"unknown lidar class set {spec!r}; known: {', '.join(known)} or a {{names, groups}} mapping")
        spec = read_yaml(path) or {}
    if not isinstance(spec, Mapping) or "names" not in spec or "groups" not in spec:
        raise RossConfigError(f"lidar class set {spec!r}: expected 'rellis', a conf/classes name or {{names, groups}}")
    names = [str(n) for n in spec["names"]]
    return names, build_remap(names, spec["groups"])


def representative_ids(remap: np.ndarray, num_classes: int, counts: np.ndarray | None = None) -> list[int]:
    """The RELLIS-3D id standing for each training class when predictions go back to RELLIS ids.

    Training class ``c`` (``remap[id] == c``) maps back to its most frequent member in ``counts``
    (``(L,)`` points per RELLIS id, e.g. of the training split), ties and unseen classes to the
    smallest member id: for ``cls3`` typically ground -> grass, bushes -> bush, obstacles -> tree.
    With the ``rellis`` set every class has one member, so the mapping is exact.
    """
    remap = np.asarray(remap)
    full = np.zeros(len(remap), np.int64)
    if counts is not None:
        counts = np.asarray(counts, np.int64)[: len(remap)]
        full[: len(counts)] = counts
    out = []
    for c in range(int(num_classes)):
        members = np.flatnonzero(remap == c)
        if members.size == 0:
            raise RossConfigError(f"lidar class set: training class {c} has no RELLIS-3D member")
        out.append(int(members[np.argmax(full[members])]))
    return out
