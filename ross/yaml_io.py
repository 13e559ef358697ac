"""YAML files: read with libyaml's C loader when present (~10x faster than pure Python), written
atomically."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from ross.errors import RossDataError

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def read_yaml(path: str | Path) -> Any:
    """The document of ``path`` (``None`` when empty); invalid YAML raises :class:`RossDataError`."""
    try:
        with open(path) as f:
            return yaml.load(f, Loader=_Loader)
    except yaml.YAMLError as e:
        raise RossDataError(f"{path}: not valid YAML ({e})") from None


def write_yaml(path: Path, data: dict[str, Any]) -> None:
    """Write YAML atomically (temporary name, then rename)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        yaml.safe_dump(data, f, sort_keys=False)
    os.replace(tmp, path)
