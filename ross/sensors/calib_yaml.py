"""``calib.yaml``: a recording's extrinsics and sensor parameters (:class:`Calib`).

Every source reads one: a twin folder's ``calib.yaml`` (and ``truth/calib.yaml``), the one inside
or beside a bag, a radar-PNG folder's; ``ross calib`` writes one with the estimated extrinsic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ross.errors import RossDataError
from ross.fileio import read_yaml
from ross.geometry import require_rigid


@dataclass
class Calib:
    """Extrinsics and sensor parameters of a sequence (``calib.yaml``).

    ``T_radar_lidar`` maps lidar points into the radar frame; ``T_imu_lidar`` likewise (optional:
    only needed where the IMU is used; ``None`` when the file has none).
    ``radar`` holds resolution_m, range_offset_m, encoder_size, azimuths, bins; ``lidar`` the model.
    """

    T_radar_lidar: np.ndarray
    T_imu_lidar: np.ndarray | None = None
    radar: dict[str, Any] = field(default_factory=dict)
    lidar: dict[str, Any] = field(default_factory=dict)

    def radar_params(self) -> tuple[float | None, float, int | None]:
        """``(resolution_m, range_offset_m, encoder_size)`` of the radar; None where not given."""
        res, enc = self.radar.get("resolution_m"), self.radar.get("encoder_size")
        return (None if res is None else float(res), float(self.radar.get("range_offset_m", 0.0)),
                None if enc is None else int(enc))

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"T_radar_lidar": np.asarray(self.T_radar_lidar, dtype=float).tolist()}
        if self.T_imu_lidar is not None:
            d["T_imu_lidar"] = np.asarray(self.T_imu_lidar, dtype=float).tolist()
        d.update(radar=dict(self.radar), lidar=dict(self.lidar))
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str) -> "Calib":
        try:
            return cls(
                T_radar_lidar=require_rigid(np.array(d["T_radar_lidar"], dtype=float), f"{where}: T_radar_lidar"),
                T_imu_lidar=None if d.get("T_imu_lidar") is None else
                require_rigid(np.array(d["T_imu_lidar"], dtype=float), f"{where}: T_imu_lidar"),
                radar=dict(d.get("radar", {})),
                lidar=dict(d.get("lidar", {})),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise RossDataError(f"{where}: malformed calibration ({e!r})") from None


def read_calib(path: str | Path) -> Calib:
    """Read a ``calib.yaml``."""
    path = Path(path)
    if not path.is_file():
        raise RossDataError(f"{path}: calibration file not found")
    return Calib.from_dict(read_yaml(path) or {}, str(path))
