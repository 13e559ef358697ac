"""Which ``T_radar_lidar`` label generation projects through (``source.extrinsics``).

* ``nominal``: the recording's ``calib.yaml`` as measured (the default of ``ross labels``);
* ``truth``: the twin's ``truth/calib.yaml`` (to isolate the other stages from calibration);
* ``calibrated``: the twin rig's calibration session, calibrated by ``ross calib``
  (:func:`ross.calib.twin_session.twin_calibration`; resolved to a path by ``ensure_dataset``);
* a path: a calibration file (``ross calib ... out=FILE``, or a real rig's 4x4 YAML / text /
  x-y-z-roll-pitch-yaw file, read by :func:`ross.calib.files.read_calib_file`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ross.datasets.sources.base import Recording
from ross.errors import RossConfigError
from ross.geometry import require_rigid

CHOICES = ("nominal", "truth", "calibrated")


def radar_lidar_extrinsic(rec: Recording, source_cfg: Mapping[str, Any]) -> np.ndarray:
    """The 4x4 ``T_radar_lidar`` that ``source_cfg["extrinsics"]`` selects for ``rec``."""
    choice = str(source_cfg.get("extrinsics", "nominal"))
    where = f"sequence {rec.name}: source.extrinsics={choice}"
    if choice == "nominal":
        T = rec.calib.T_radar_lidar
    elif choice == "truth":
        if rec.truth_calib is None:
            raise RossConfigError(f"{where}, but the source has no true calibration (only the twin has)")
        T = rec.truth_calib.T_radar_lidar
    elif choice == "calibrated":
        raise RossConfigError(f"{where} is the twin's own calibration session (data=twin resolves it); for other "
                              "sources calibrate with `ross calib raw_dir=SESSION out=FILE` and pass "
                              "source.extrinsics=FILE")
    else:
        path = Path(choice)
        if not path.is_file():
            raise RossConfigError(f"{where}: no such file; expected one of {', '.join(CHOICES)} or the path of a "
                                  "calibration file (ross calib ... out=FILE)")
        from ross.calib.files import read_calib_file

        T = read_calib_file(path)[0].T_radar_lidar
    return require_rigid(T, f"sequence {rec.name}: T_radar_lidar")
