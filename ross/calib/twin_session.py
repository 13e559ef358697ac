"""The twin rig's calibration session: what ``source.extrinsics=calibrated`` means for the twin.

A twin recording of seed ``s`` is made by one rig whose radar mount is off its nominal by the
seed's mounting error (:func:`ross.sim.sequence.mounting_error`). Its calibration session is
the ``calib`` preset (three reflectors, eleven stops) recorded by the same rig: same seed, same
``mounting.*`` overrides. :func:`twin_calibration` generates it beside the recording
(``<raw_dir>/../calib_session``, resumable) and runs ``ross calib`` on it once, as a user of
a real rig would before labelling: step 1 of the paper's flow.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

ESTIMATE_NAME = "calib_estimated.yaml"


def session_dir(raw_dir: str | Path) -> Path:
    """Where the calibration session of the twin recording ``raw_dir`` lives."""
    return Path(raw_dir).parent / "calib_session"


def rig_overrides(overrides: Any) -> list[str]:
    """The ``mounting.*`` sim overrides (the rig's; the other overrides size the recording)."""
    return [str(o) for o in overrides or () if str(o).lstrip("+~").startswith("mounting.")]


def twin_calibration(raw_dir: str | Path, sim: Mapping[str, Any]) -> Path:
    """Path of the calibrated calib.yaml of the rig that recorded the twin ``raw_dir``.

    ``sim`` is the data config's ``sim`` node (``seed``, ``overrides``). The session is generated
    when missing; the estimate is (re)computed when missing or older than the session."""
    from ross.calib.output import calibrate_to_file
    from ross.config import compose
    from ross.sim import generate

    session = session_dir(raw_dir)
    seed = int(sim.get("seed", 0))
    meta = session / "seq_00" / "meta.yaml"
    if not meta.is_file():
        print(f"twin calibration session (calib preset, seed {seed}) -> {session}", flush=True)
    # resumes when complete and of the same configuration, regenerates when not (overwrite)
    generate(session, preset="calib", seed=seed, overrides=[*rig_overrides(sim.get("overrides")), "overwrite=true"])
    out = session / ESTIMATE_NAME
    if out.is_file() and out.stat().st_mtime >= meta.stat().st_mtime:
        return out
    t = time.perf_counter()
    cfg = compose("calib", [f"raw_dir={session}", f"out={out}", "progress=false"])
    _, res, _ = calibrate_to_file(session, out, cfg)
    print(f"ross calib {session}: {len(res.pairs)} targets at {len(set(res.pairs.stop.tolist()))} stops, "
          f"rms residual {float((res.residuals_m**2).mean() ** 0.5) * 100:.1f} cm -> {out} "
          f"({time.perf_counter() - t:.0f} s)", flush=True)
    return out
