"""Label sets: which ids a recording's label files carry, and their RELLIS-3D ids.

Label generation votes in RELLIS-3D ids. ``lidar_labels.id_map`` says what the stored ids are:

* ``null``: RELLIS-3D ids already (the twin, RELLIS-3D itself);
* ``semantickitti``: SemanticKITTI ids, mapped by :data:`ross.taxonomy.SEMANTICKITTI_TO_RELLIS`;
* a mapping ``{stored id: RELLIS-3D id or class name}``, inline or as a YAML file of one.

The active set is the RELLIS-3D ids, or the map's keys; id 0 is void in every set. A point whose
id is outside it is an error naming the ids, their share of the points and both ways out, unless
``lidar_labels.unknown_ids=drop``: then it becomes void, and the points dropped per id are counted
(:meth:`LabelSet.notices`, printed and in the report). Without this check SemanticKITTI's 40
(road) and 70 (vegetation) would vanish from the vote without a word.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ross.errors import RossConfigError, RossDataError
from ross.fileio import read_yaml
from ross.notices import Notice, few
from ross.taxonomy import NAME_TO_ID, RELLIS3D, SEMANTICKITTI_TO_RELLIS, rellis_id

MAX_ID = 1 << 16  # label files keep the class in their low 16 bits
UNKNOWN = ("error", "drop")


def _rellis(value: Any, where: str) -> int:
    if isinstance(value, str) and not value.isdigit():
        if value not in NAME_TO_ID:
            raise RossConfigError(f"{where}: {value!r} is not a RELLIS-3D class name ({', '.join(NAME_TO_ID)})")
        return rellis_id(value)
    rid = int(value)
    if rid not in RELLIS3D:
        raise RossConfigError(f"{where}: {rid} is not a RELLIS-3D id ({', '.join(map(str, sorted(RELLIS3D)))})")
    return rid


def _mapping(id_map: Any) -> tuple[str, Mapping[Any, Any]]:
    """``(name, {stored id: RELLIS id or name})`` of an ``id_map`` option."""
    if isinstance(id_map, Mapping):
        return "the lidar_labels.id_map table", id_map
    if id_map == "semantickitti":
        return "SemanticKITTI", SEMANTICKITTI_TO_RELLIS
    if id_map == "rellis3d":
        return "RELLIS-3D", {i: i for i in RELLIS3D}
    path = Path(str(id_map)).expanduser()
    if not path.is_file():
        raise RossConfigError(f"lidar_labels.id_map={id_map!r}: expected null, semantickitti, a mapping "
                              "{id: RELLIS-3D id or name}, or the path of a YAML file of one (file not found)")
    table = read_yaml(path)
    if not isinstance(table, Mapping) or not table:
        raise RossDataError(f"{path}: an id map is a YAML mapping {{stored id: RELLIS-3D id or class name}}")
    return str(path), table


class LabelSet:
    """Stored label ids -> RELLIS-3D ids, with the ids outside the active set refused or dropped.

    Args:
        id_map: ``None`` (RELLIS-3D ids), ``"semantickitti"``, a mapping, or a YAML file of one.
        unknown_ids: ``error`` (default) or ``drop`` (to void, counted).
    """

    def __init__(self, id_map: Any = None, unknown_ids: str = "error") -> None:
        if unknown_ids not in UNKNOWN:
            raise RossConfigError(f"lidar_labels.unknown_ids={unknown_ids!r}; expected error or drop")
        self.drop = unknown_ids == "drop"
        self.name, table = _mapping("rellis3d" if id_map is None else id_map)
        self.lut = np.full(MAX_ID, -1, dtype=np.int32)
        self.lut[0] = 0
        for key, value in table.items():
            try:
                src = int(key)
            except (TypeError, ValueError):
                raise RossConfigError(f"{self.name}: key {key!r} is not an integer label id") from None
            if not 0 <= src < MAX_ID:
                raise RossConfigError(f"{self.name}: label id {src} outside 0..{MAX_ID - 1}")
            self.lut[src] = _rellis(value, f"{self.name}: id {src}")
        self.identity = id_map is None
        self.dropped: Counter[int] = Counter()

    def __call__(self, labels: np.ndarray, where: str) -> np.ndarray:
        """``(N,)`` uint16 RELLIS-3D ids of stored ``labels (N,)``; outside the set: error or void."""
        mapped = self.lut[np.asarray(labels, dtype=np.int64) & (MAX_ID - 1)]
        bad = mapped < 0
        if not bad.any():
            return mapped.astype(np.uint16)
        ids, counts = np.unique(np.asarray(labels)[bad], return_counts=True)
        if not self.drop:
            n = int(bad.sum())
            raise RossDataError(
                f"{where}: {n} of {len(labels)} points ({100.0 * n / len(labels):.1f} %) carry label ids "
                f"{ids.tolist()} that are not {self.name} ids; map them (lidar_labels.id_map=semantickitti, "
                "or a table {id: RELLIS-3D id or name}) or drop them (lidar_labels.unknown_ids=drop)")
        self.dropped.update(dict(zip(ids.tolist(), counts.tolist())))
        return np.where(bad, 0, mapped).astype(np.uint16)

    def notices(self, points: int) -> list[Notice]:
        """The points dropped (``unknown_ids=drop``), per id, as one notice (of ``points`` read)."""
        if not self.dropped:
            return []
        ids = sorted(self.dropped)
        per_id = few([f"{i} ({self.dropped[i]} points)" for i in ids], limit=6)
        return [Notice("dropped", sum(self.dropped.values()), "lidar points",
                       f"label ids {per_id} are not {self.name} ids (lidar_labels.unknown_ids=drop)", of=points)]
