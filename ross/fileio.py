"""Small file helpers: writes that never leave a half-written file, and YAML read with libyaml's
C loader when present (~10x faster than pure Python)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from ross.errors import RossDataError

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, hidden) to write to: renamed to ``path``
    when the block ends without error, removed otherwise."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, creating its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write ``image`` (uint8 / uint16, 1 or 3 channels) as a PNG atomically; a failed encode
    raises :class:`RossDataError`."""
    with atomic_path(path) as tmp:
        try:
            ok = cv2.imwrite(str(tmp), np.ascontiguousarray(image))
        except cv2.error as e:
            raise RossDataError(f"{path}: could not write PNG ({str(e).strip().splitlines()[-1]})") from None
        if not ok:
            raise RossDataError(f"{path}: could not write PNG")


def read_yaml(path: str | Path) -> Any:
    """The document of ``path`` (``None`` when empty); invalid YAML raises :class:`RossDataError`."""
    try:
        with open(path) as f:
            return yaml.load(f, Loader=_Loader)
    except yaml.YAMLError as e:
        raise RossDataError(f"{path}: not valid YAML ({e})") from None


def write_yaml(path: Path, data: dict[str, Any]) -> None:
    """Write YAML atomically (temporary name, then rename)."""
    write_text(path, yaml.safe_dump(data, sort_keys=False))


def list_stamps(folder: Path, suffix: str) -> np.ndarray:
    """Sorted int64 stamps of the files ``<stamp><suffix>`` in ``folder`` (none if it is missing)."""
    if not folder.is_dir():
        return np.zeros(0, dtype=np.int64)
    names = [p.name[: -len(suffix)] for p in folder.iterdir() if p.name.endswith(suffix)]
    return np.array(sorted(int(n) for n in names if n.isdigit()), dtype=np.int64)
