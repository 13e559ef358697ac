"""What `ross calib` writes: the calib.yaml (twin keys + a ``calibration`` report) and the picture;
:func:`calibrate_to_file` calibrates a twin folder and writes both (the command, the twin session).

The calib.yaml keeps the input's keys (``T_radar_lidar``, ``T_imu_lidar``, ``radar``, ``lidar``;
:class:`ross.sensors.calib_yaml.Calib`) with the estimated ``T_radar_lidar``, so label
generation reads it as it reads any sequence's calibration; the ``calibration`` block records
the nominal it started from, the result as x/y/z/roll/pitch/yaw and the residual per target.

The picture: the radar Cartesian image of one stop (its scans averaged), with the LIDAR
target centres projected by the nominal extrinsic (red) and by the estimate (green).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import cv2
import numpy as np

from ross.calib.pipeline import CalibResult, calibrate
from ross.errors import RossDataError
from ross.fileio import write_png, write_yaml
from ross.geometry import to_xyz_rpy, transform_points
from ross.sensors.calib_yaml import Calib
from ross.sensors.navtech import PolarToCartesian, xy_to_pixel
from ross.sensors.twin_folder import TwinFolder


def xyz_rpy_dict(T: np.ndarray) -> dict[str, float]:
    v = to_xyz_rpy(T)
    return {k: round(float(x), 6) for k, x in zip(("x", "y", "z", "roll", "pitch", "yaw"), v)}


def write_calib_yaml(path: Path, seq: TwinFolder, res: CalibResult, method: str) -> None:
    """Write ``path`` atomically: the sequence's calib with ``T_radar_lidar`` = the estimate."""
    c = seq.calib
    doc = Calib(res.T_final, c.T_imu_lidar, radar=dict(c.radar), lidar=dict(c.lidar)).to_dict()
    doc["calibration"] = {
        "method": method,
        "source": str(seq.path),
        "frames": "REP-103 (x forward, y left, z up); T_radar_lidar maps lidar points into the radar frame",
        "nominal_T_radar_lidar": np.asarray(res.T_nominal).tolist(),
        "estimate_xyz_rpy": xyz_rpy_dict(res.T_final),
        "nominal_xyz_rpy": xyz_rpy_dict(res.T_nominal),
        "refined_z_roll_pitch": bool(res.refined),
        "stops_used": sorted({int(s) for s in res.pairs.stop}),
        "targets": [{"stop": int(s), "lidar_xyz": [round(float(v), 4) for v in p],
                     "range_residual_m": round(float(e[0]), 4), "azimuth_residual_m": round(float(e[1]), 4)}
                    for s, p, e in zip(res.pairs.stop, res.pairs.lidar_xyz, res.residuals_m)],
        "rms_residual_m": round(float(np.sqrt(np.mean(res.residuals_m**2))), 4),
        "notes": list(res.notes),
    }
    write_yaml(path, doc)


def projection_picture(path: Path, seq: TwinFolder, res: CalibResult, *, size_px: int = 600) -> None:
    """PNG of the first used stop: averaged radar image, LIDAR centres by nominal (red) / estimate (green).

    The grid is wide enough for the stop's targets (DESIGN grid: forward up, left left)."""
    stop_id = int(res.pairs.stop[0])
    reach = float(np.linalg.norm(res.pairs.lidar_xyz[res.pairs.stop == stop_id], axis=1).max()) + 3.0
    resolution_m = 2 * reach / size_px
    st = next(s for s in res.stops if s.index == stop_id)
    rs = seq.radar_stamps_us
    stamps = rs[(rs >= st.t0_us) & (rs <= st.t1_us)]
    p2c = PolarToCartesian(size_px, resolution_m)
    img = np.mean([p2c(seq.read_radar(int(s))).astype(np.float64) for s in stamps[:8]], axis=0)
    lo, hi = np.percentile(img, [50, 99.9])
    grey = (np.clip((img - lo) / max(hi - lo, 1e-9), 0, 1) * 255).astype(np.uint8)
    out = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    sel = res.pairs.stop == stop_id
    for T, colour, r in ((res.T_nominal, (0, 0, 255), 7), (res.T_final, (0, 255, 0), 4)):
        q = transform_points(T, res.pairs.lidar_xyz[sel])
        row, col = xy_to_pixel(q[:, 0], q[:, 1], size_px, resolution_m)
        for i, j in zip(row.tolist(), col.tolist()):
            cv2.circle(out, (j, i), r, colour, 1, cv2.LINE_AA)
    cv2.putText(out, "lidar targets: red = nominal, green = calibrated", (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (255, 255, 255), 1, cv2.LINE_AA)
    write_png(path, out)


def find_sequence(raw_dir: Path) -> Path:
    """The sequence folder ``raw_dir`` or the single one inside it."""
    if (raw_dir / "meta.yaml").is_file() or (raw_dir / "calib.yaml").is_file():
        return raw_dir
    if not raw_dir.is_dir():
        raise RossDataError(f"raw_dir={raw_dir}: folder not found")
    inner = sorted(p for p in raw_dir.iterdir() if (p / "meta.yaml").is_file())
    if len(inner) != 1:
        raise RossDataError(f"raw_dir={raw_dir}: expected a sequence folder or a folder with exactly one, "
                            f"found {len(inner)} ({', '.join(p.name for p in inner[:5]) or 'none'})")
    return inner[0]


def calibrate_to_file(raw_dir: Path, out: Path, cfg: Any, progress: Callable[[str, int, int], None] | None = None
                      ) -> tuple[Any, Any, list[str]]:
    """Calibrate the sequence in ``raw_dir`` (``cfg``: conf/calib.yaml), write ``out`` (and the
    projection picture unless ``cfg.figure`` is false); ``(sequence, CalibResult, paths written)``."""
    from ross.calib.refine import load_energy_model

    seq = TwinFolder(find_sequence(raw_dir))
    model = load_energy_model(cfg.energy_model)
    res = calibrate(seq, cfg, progress=progress, energy_model=model)
    method = "reflectors: CFAR + octahedron fit + Kabsch/LM" + (" + energy MLP (z, roll, pitch)" if model else "")
    write_calib_yaml(out, seq, res, method)
    wrote = [str(out)]
    if cfg.figure is not False and str(cfg.figure).lower() != "false":
        fig = out.with_name(out.stem + "_projection.png") if cfg.figure is None else Path(str(cfg.figure))
        projection_picture(fig, seq, res)
        wrote.append(str(fig))
    return seq, res, wrote
