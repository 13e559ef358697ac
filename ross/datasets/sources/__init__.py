"""Dataset plugins yielding in-memory scans: the twin's folders, ROS bags, radar-PNG folders.

``make_source(kind, raw_dir, **options)`` builds one by its ``source.kind``; a new source is a
:class:`~ross.datasets.sources.base.Source` subclass added to :data:`SOURCES`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ross.datasets.sources.base import Recording, Source
from ross.datasets.sources.folder import FolderSource
from ross.datasets.sources.rosbag import RosbagSource
from ross.datasets.sources.twin import TwinSource
from ross.errors import RossConfigError

SOURCES: dict[str, type[Source]] = {"twin": TwinSource, "rosbag": RosbagSource, "folder": FolderSource}


def make_source(kind: str, raw_dir: str | Path, **options: Any) -> Source:
    """The source of ``kind`` over ``raw_dir`` (options: the rest of the ``source`` config)."""
    if kind not in SOURCES:
        raise RossConfigError(f"source.kind={kind!r}; expected one of {', '.join(SOURCES)}")
    return SOURCES[kind](raw_dir, **options)


__all__ = ["Recording", "Source", "SOURCES", "make_source"]
