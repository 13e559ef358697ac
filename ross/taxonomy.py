"""The RELLIS-3D ontology and the class merges of the ROSS paper.

Ids on disk are RELLIS-3D ids (0 = void). A *class configuration* groups RELLIS class
names into training classes; :func:`build_remap` turns it into a 256-entry lookup table
RELLIS id -> training id, with :data:`IGNORE_INDEX` (255) for everything not in a group.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ross.errors import RossConfigError, RossDataError

IGNORE_INDEX = 255

#: RELLIS-3D id -> (name, RGB colour), as in the dataset's ontology.
RELLIS3D: dict[int, tuple[str, tuple[int, int, int]]] = {
    0: ("void", (0, 0, 0)),
    1: ("dirt", (108, 64, 20)),
    3: ("grass", (0, 102, 0)),
    4: ("tree", (0, 255, 0)),
    5: ("pole", (0, 153, 153)),
    6: ("water", (0, 128, 255)),
    7: ("sky", (0, 0, 255)),
    8: ("vehicle", (255, 255, 0)),
    9: ("object", (255, 0, 127)),
    10: ("asphalt", (64, 64, 64)),
    12: ("building", (255, 0, 0)),
    15: ("log", (102, 0, 0)),
    17: ("person", (204, 153, 255)),
    18: ("fence", (102, 0, 204)),
    19: ("bush", (255, 153, 204)),
    23: ("concrete", (170, 170, 170)),
    27: ("barrier", (41, 121, 255)),
    31: ("puddle", (134, 255, 239)),
    33: ("mud", (99, 66, 34)),
    34: ("rubble", (110, 22, 138)),
}

RELLIS_IDS: tuple[int, ...] = tuple(sorted(RELLIS3D))
NAME_TO_ID: dict[str, int] = {name: i for i, (name, _) in RELLIS3D.items()}

#: The paper's merges (Sec. "Experiments and Results").
GROUND = ("grass", "dirt", "asphalt", "concrete", "puddle", "mud")
BUSHES = ("bush",)
OBSTACLES = ("vehicle", "barrier", "log", "pole", "object", "building", "person", "fence", "tree", "rubble")


#: SemanticKITTI's ids (its ``semantic-kitti.yaml`` ``labels``) as RELLIS-3D class names. Where the
#: ontologies cut differently the nearest RELLIS-3D class is taken: ``vegetation`` (bushes, shrubs
#: and tree crowns) -> bush, ``trunk`` -> tree, ``terrain`` (grass and soil) -> grass, road-like
#: ground -> asphalt, ``sidewalk`` -> concrete, two-wheelers and their riders -> vehicle / person,
#: ``moving-*`` as their static class, ``unlabeled`` and ``outlier`` -> void.
SEMANTICKITTI_TO_RELLIS: dict[int, str] = {
    0: "void", 1: "void", 10: "vehicle", 11: "vehicle", 13: "vehicle", 15: "vehicle", 16: "vehicle",
    18: "vehicle", 20: "vehicle", 30: "person", 31: "person", 32: "person", 40: "asphalt", 44: "asphalt",
    48: "concrete", 49: "dirt", 50: "building", 51: "fence", 52: "building", 60: "asphalt", 70: "bush",
    71: "tree", 72: "grass", 80: "pole", 81: "pole", 99: "object", 252: "vehicle", 253: "person",
    254: "person", 255: "person", 256: "vehicle", 257: "vehicle", 258: "vehicle", 259: "vehicle",
}


def rellis_id(name: str) -> int:
    """The RELLIS-3D id of class ``name``; a clear error for an unknown name."""
    try:
        return NAME_TO_ID[name]
    except KeyError:
        raise RossConfigError(
            f"unknown RELLIS-3D class name {name!r}; known: {', '.join(NAME_TO_ID)}"
        ) from None


def build_remap(names: Sequence[str], groups: Mapping[str, Sequence[str]]) -> np.ndarray:
    """Lookup table ``(256,) uint8``: RELLIS id -> training id (index in ``names``), 255 elsewhere.

    ``groups`` maps each training class name to the RELLIS class names it merges. A group
    missing for a name, an unknown RELLIS name, or a RELLIS class in two groups is an error.
    """
    names = list(names)
    if set(groups) != set(names):
        raise RossConfigError(
            f"class groups {sorted(groups)} do not match class names {names}"
        )
    table = np.full(256, IGNORE_INDEX, dtype=np.uint8)
    owner: dict[str, str] = {}
    for train_id, name in enumerate(names):
        for member in groups[name]:
            rid = rellis_id(member)
            if member in owner:
                raise RossConfigError(
                    f"RELLIS-3D class {member!r} is in two groups: {owner[member]!r} and {name!r}"
                )
            owner[member] = name
            table[rid] = train_id
    return table


def check_rellis_ids(labels: np.ndarray, where: str) -> None:
    """Raise :class:`RossDataError` if ``labels`` holds an id that RELLIS-3D does not have."""
    present = np.unique(labels)
    unknown = sorted(set(present.tolist()) - set(RELLIS_IDS))
    if unknown:
        raise RossDataError(f"{where}: label ids {unknown} are not RELLIS-3D ids {list(RELLIS_IDS)}")


def colour_table() -> np.ndarray:
    """``(256, 3) uint8`` RGB colour per RELLIS id (black for unused ids)."""
    table = np.zeros((256, 3), dtype=np.uint8)
    for i, (_, rgb) in RELLIS3D.items():
        table[i] = rgb
    return table


def class_colours(names: Sequence[str], groups: Mapping[str, Sequence[str]]) -> np.ndarray:
    """``(K, 3) uint8`` RGB colour per training class: the RELLIS-3D colour of the first class of its
    group (cls3: ground = grass green, bushes = bush pink, obstacles = vehicle yellow); grey for an
    empty group."""
    build_remap(names, groups)  # the same checks: every name has a group of known, distinct classes
    table = colour_table()
    out = np.full((len(names), 3), 128, dtype=np.uint8)
    for k, name in enumerate(names):
        if len(groups[name]):
            out[k] = table[rellis_id(groups[name][0])]
    return out
