"""``ross calib raw_dir=DIR out=FILE [key=value ...]``: LIDAR-RADAR extrinsic calibration.

Hydra overrides of ``conf/calib.yaml``. ``raw_dir`` is a sequence folder recorded at the
reflector stops (or a folder holding exactly one); ``out`` the calib.yaml written (the input's
keys with the estimated ``T_radar_lidar``, and a ``calibration`` report block). A picture of
the LIDAR targets projected onto the radar image before and after goes beside it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ross.progress import ProgressBars


def summary(res, seq_name: str, out: Path, truth=None) -> str:
    """One screen: stops, targets, the estimate against the nominal, residuals, notes."""
    from ross.calib.output import xyz_rpy_dict

    nom, est = xyz_rpy_dict(res.T_nominal), xyz_rpy_dict(res.T_final)
    lines = [f"ross calib: {seq_name}: {len(set(res.pairs.stop.tolist()))} stops used ({len(res.notes)} skipped), "
             f"{len(res.pairs)} target pairs; z/roll/pitch {'refined from return energy' if res.refined else 'kept nominal'}",
             f"  {'':10}{'x m':>9}{'y m':>9}{'z m':>9}{'roll°':>8}{'pitch°':>8}{'yaw°':>8}"]

    def row(name, d):
        return (f"  {name:<10}{d['x']:9.4f}{d['y']:9.4f}{d['z']:9.4f}{np.degrees(d['roll']):8.3f}"
                f"{np.degrees(d['pitch']):8.3f}{np.degrees(d['yaw']):8.3f}")

    lines += [row("nominal", nom), row("estimate", est)]
    if truth is not None:
        lines.append(row("truth", xyz_rpy_dict(truth)))
    r = res.residuals_m
    lines.append(f"  residuals per target (m): range rms {np.sqrt(np.mean(r[:, 0] ** 2)):.3f} max {np.abs(r[:, 0]).max():.3f}, "
                 f"azimuth rms {np.sqrt(np.mean(r[:, 1] ** 2)):.3f} max {np.abs(r[:, 1]).max():.3f}")
    lines += [f"  note: {n}" for n in res.notes]
    lines.append(f"  wrote {out}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ross calib`` (a RossError propagates to ross.cli: one line, exit 2)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    from ross.calib.output import calibrate_to_file
    from ross.config import compose_command

    cfg = compose_command("calib", argv, "ross calib raw_dir=DIR out=FILE [key=value ...]")
    raw_dir, out = Path(str(cfg.raw_dir)), Path(str(cfg.out))
    with ProgressBars(bool(cfg.progress), transient=True) as bars:
        seq, res, wrote = calibrate_to_file(raw_dir, out, cfg, progress=bars.set)
    print(summary(res, seq.name, " and ".join(wrote), seq.truth_calib.T_radar_lidar if seq.truth_calib else None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
