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
