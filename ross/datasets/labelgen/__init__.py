"""Label generation (the paper's Fig. 1): labelled lidar sweeps accumulated along the odometry,
a label voted per voxel, the voxel map projected onto every radar scan → HDF5 training files.

Entry points: :func:`ensure_dataset` (the data module's ``prepare_data`` hook) and
``ross labels`` (:mod:`ross.commands.labels`).
"""

from __future__ import annotations

from typing import Any


def ensure_dataset(cfg: Any):  # noqa: ANN201 - returns pathlib.Path
    """Make sure the HDF5 folder of ``cfg`` (a data config's ``generate`` node) is complete and fresh.

    See :func:`ross.datasets.labelgen.prepare.ensure_dataset`.
    """
    from ross.datasets.labelgen.prepare import ensure_dataset as _ensure

    return _ensure(cfg)


__all__ = ["ensure_dataset"]
