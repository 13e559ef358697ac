"""Per-point LIDAR labels (RELLIS-3D ids): from the recording's label files, or from a model.

The model interface is one callable: ``labeller(points (N, 4) float32 x,y,z,intensity in the
lidar frame) -> (N,) RELLIS-3D ids``. ``lidar_labels.kind=model`` builds it with
``hydra.utils.instantiate(lidar_labels.model)`` (a ``_target_`` returning such a callable): the
trained Cylinder3D checkpoint's :func:`ross.models.lidar_inference.load_point_labeller`
(``lidar_labels=model lidar_labels.ckpt=FILE``) or the height baseline (``lidar_labels=height``);
another segmentation network plugs in without touching this code.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ross.datasets.labelgen.label_sets import LabelSet
from ross.errors import RossConfigError, RossDataError
from ross.notices import Notice
from ross.sensors.lidar import LidarSweep
from ross.taxonomy import check_rellis_ids


class PointLabeller(Protocol):
    """``points (N, 4) float32 (lidar frame, m; intensity) -> (N,) RELLIS-3D ids``."""

    def __call__(self, points: np.ndarray) -> np.ndarray: ...


class FileLabels:
    """The labels stored with each sweep (``.label`` files, a bag's ``label`` field), as RELLIS-3D
    ids through their :class:`~ross.datasets.labelgen.label_sets.LabelSet`."""

    def __init__(self, label_set: LabelSet | None = None) -> None:
        self.label_set = label_set or LabelSet()

    def __call__(self, scan: LidarSweep, where: str) -> np.ndarray:
        if scan.labels is None:
            raise RossDataError(f"{where}: lidar sweep at {scan.stamp_us} us has no labels "
                                "(lidar_labels=file needs .label files); use lidar_labels=model "
                                "lidar_labels.ckpt=FILE or lidar_labels=height")
        return self.label_set(scan.labels, where)

    def notices(self, points: int) -> list[Notice]:
        return self.label_set.notices(points)


class ModelLabels:
    """Labels predicted by a :class:`PointLabeller` from the sweep's points."""

    def __init__(self, labeller: PointLabeller) -> None:
        self.labeller = labeller

    def __call__(self, scan: LidarSweep, where: str) -> np.ndarray:
        labels = np.asarray(self.labeller(scan.points))
        if labels.shape != (len(scan.points),):
            raise RossDataError(f"{where}: the lidar model returned labels of shape {labels.shape} "
                                f"for {len(scan.points)} points")
        check_rellis_ids(labels, f"{where}: lidar model output")
        return labels.astype(np.uint16, copy=False)

    def notices(self, points: int) -> list[Notice]:
        return []


def make_labeller(cfg: Mapping[str, Any]) -> FileLabels | ModelLabels:
    """The per-sweep label function of ``lidar_labels.kind`` (``file`` | ``model``); ``file``
    reads ``id_map`` and ``unknown_ids`` (:mod:`ross.datasets.labelgen.label_sets`)."""
    kind = str(cfg.get("kind", "file"))
    if kind == "file":
        return FileLabels(LabelSet(cfg.get("id_map"), str(cfg.get("unknown_ids", "error"))))
    if kind == "model":
        model_cfg = cfg.get("model")
        if not model_cfg or "_target_" not in model_cfg:
            raise RossConfigError("lidar_labels=model needs lidar_labels.model with a _target_ "
                                  "(a builder returning points (N, 4) -> RELLIS ids (N,))")
        from ross.utils.instantiate import instantiate

        return ModelLabels(instantiate(dict(model_cfg)))
    raise RossConfigError(f"lidar_labels.kind={kind!r}; expected file or model")


def labeller_fingerprint(cfg: Mapping[str, Any]) -> str | None:
    """Size-and-time hash of the checkpoint ``lidar_labels.ckpt`` when the labels come from one
    (a retrained ``last.ckpt`` at the same path makes label files stale); None otherwise."""
    ckpt = cfg.get("ckpt") if str(cfg.get("kind", "file")) == "model" else None
    if not ckpt or not Path(str(ckpt)).expanduser().is_file():
        return None
    from ross.datasets.sources.base import file_fingerprint

    return file_fingerprint([Path(str(ckpt)).expanduser()])


class HeightLabeller:
    """A model-free baseline labeller: ``ground_id`` below ``ground_z_m`` (lidar frame), else ``obstacle_id``.

    It is ``lidar_labels=height`` (``conf/labels/lidar_labels/height.yaml``): the model path without
    a trained network; ``lidar_labels=model lidar_labels.ckpt=FILE`` runs a trained Cylinder3D.
    """

    def __init__(self, *, ground_z_m: float = -1.0, ground_id: int = 3, obstacle_id: int = 9) -> None:
        self.ground_z_m, self.ground_id, self.obstacle_id = float(ground_z_m), int(ground_id), int(obstacle_id)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        z = points[:, 2]
        out = np.where(z < self.ground_z_m, self.ground_id, self.obstacle_id).astype(np.uint16)
        out[~np.any(points[:, :3] != 0, axis=1)] = 0
        return out


def build_height_labeller(*, ground_z_m: float = -1.0, ground_id: int = 3, obstacle_id: int = 9) -> HeightLabeller:
    """Builder for ``_target_`` (keyword-only)."""
    return HeightLabeller(ground_z_m=ground_z_m, ground_id=ground_id, obstacle_id=obstacle_id)
