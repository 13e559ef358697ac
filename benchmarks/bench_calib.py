"""Accuracy of `ross calib` on the twin's ``calib`` preset over seeds (issue 9, item 8).

    python benchmarks/bench_calib.py --root DIR --seeds 0-9 [--generate]

For each seed: the ``calib`` preset's sequence (generated with ``--generate`` when missing),
its per-stop targets (cached in ``<seed>/calib_stops.pkl``), then the solve. The energy MLP
of the z/roll/pitch refinement is evaluated leave-one-seed-out: for seed s it is trained on
the matched targets of the other seeds (with their true extrinsic), never on s itself. The
error of each estimate against ``truth/calib.yaml`` is printed per seed and as mean |error| /
worst |error| per parameter (cm and degrees): nominal, closed form, planar solve, planar + MLP
(``ross calib``'s default with the shipped model). ``--save-model FILE`` also fits the model on
all the given seeds (the shipped ``navtech_cir_dev`` is seeds 1-9: seed 0, the rig of the
default recording, is held out).
"""

from __future__ import annotations

import argparse
import pickle
import time
from pathlib import Path

import numpy as np

from ross.calib.pipeline import collect_stops, match_all, solve
from ross.calib.refine import fit_energy_model, target_features
from ross.config import compose
from ross.geometry import to_xyz_rpy
from ross.sensors.twin_folder import TwinFolder
from ross.sim.sequence import VERSION as SIM_VERSION

PARAMS = ("x", "y", "z", "roll", "pitch", "yaw")


def seeds_arg(text: str) -> list[int]:
    """``"0-3,5"`` -> ``[0, 1, 2, 3, 5]``."""
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += range(int(a), int(b or a) + 1)
    return out


def seeds_text(seeds: list[int]) -> str:
    """``[1, 2, 3, 5]`` -> ``"1-3, 5"``."""
    runs, out = [], []
    for s in seeds:
        if runs and s == runs[-1][1] + 1:
            runs[-1][1] = s
        else:
            runs.append([s, s])
    for a, b in runs:
        out.append(f"{a}" if a == b else f"{a}-{b}")
    return ", ".join(out)


def error(T_est: np.ndarray, T_true: np.ndarray) -> np.ndarray:
    """(6,) x, y, z (cm) and roll, pitch, yaw (deg) of the estimate minus the truth."""
    d = to_xyz_rpy(T_est) - to_xyz_rpy(T_true)
    d[3:] = np.mod(d[3:] + np.pi, 2 * np.pi) - np.pi
    return np.r_[d[:3] * 100, np.degrees(d[3:])]


def stops_of(root: Path, seed: int, cfg, generate: bool):
    out = root / f"seed_{seed}"
    if generate and not (out / "seq_00" / "meta.yaml").is_file():
        from ross.sim import generate as gen

        gen(out, preset="calib", seed=seed, overrides=["progress=false", "workers=1"])
    seq = TwinFolder(out / "seq_00")
    cache = out / "calib_stops.pkl"
    if cache.is_file():
        stops, notes = pickle.loads(cache.read_bytes())
    else:
        stops, notes = collect_stops(seq, cfg)
        cache.write_bytes(pickle.dumps((stops, notes)))
    return seq, stops, notes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", type=Path, required=True)
    ap.add_argument("--seeds", type=seeds_arg, default=seeds_arg("0-9"))
    ap.add_argument("--generate", action="store_true")
    ap.add_argument("--save-model", type=Path, default=None, help="also fit the MLP on all seeds and save it")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides of conf/calib.yaml, e.g. refine.prior_deg=1.5")
    args = ap.parse_args()
    cfg = compose("calib", ["raw_dir=x", "out=y", *args.overrides])
    data = {}
    for s in args.seeds:
        t = time.perf_counter()
        seq, stops, notes = stops_of(args.root, s, cfg, args.generate)
        pairs = match_all(stops, seq.calib.T_radar_lidar, cfg, list(notes))
        data[s] = (seq.calib.T_radar_lidar, seq.truth_calib.T_radar_lidar, stops, notes, pairs)
        print(f"seed {s}: {len(stops)} stops, {len(pairs)} pairs ({time.perf_counter() - t:.0f} s)", flush=True)
    feats = {s: (target_features(d[1], d[4].lidar_xyz), d[4].energy_db) for s, d in data.items()}
    rows = {k: [] for k in ("nominal", "closed form", "planar", "planar + MLP")}
    for s, (T0, Tt, stops, notes, pairs) in data.items():
        res = solve(stops, list(notes), pairs, T0, cfg)
        rows["nominal"].append(error(T0, Tt))
        rows["closed form"].append(error(res.T_closed_form, Tt))
        rows["planar"].append(error(res.T_planar, Tt))
        others = [o for o in data if o != s]
        if others:
            X = np.concatenate([feats[o][0] for o in others])
            y = np.concatenate([feats[o][1] for o in others])
            model = fit_energy_model(X, y)
            ref = solve(stops, list(notes), pairs, T0, cfg, energy_model=model)
            rows["planar + MLP"].append(error(ref.T_final, Tt))
        print(f"seed {s}: planar " + " ".join(f"{v:+.2f}" for v in rows["planar"][-1])
              + ("  +MLP " + " ".join(f"{v:+.2f}" for v in rows["planar + MLP"][-1]) if others else "")
              + f"  range bias {res.range_bias_m:+.3f} m", flush=True)
    print(f"\n{len(data)} seeds; |error|: mean / worst (x, y, z in cm; roll, pitch, yaw in degrees)\n")
    print("| estimate | " + " | ".join(PARAMS) + " |")
    print("|---|" + "---:|" * 6)
    for name, errs in rows.items():
        if errs:
            e = np.abs(np.array(errs))
            print(f"| {name} | " + " | ".join(f"{m:.2f} / {w:.2f}" for m, w in zip(e.mean(0), e.max(0))) + " |")
    if args.save_model:
        X = np.concatenate([f[0] for f in feats.values()])
        y = np.concatenate([f[1] for f in feats.values()])
        model = fit_energy_model(X, y)
        model.about = (f"the twin's Navtech CIR-DEV model and 0.25 m octahedral reflectors (sim VERSION {SIM_VERSION}): "
                       f"{len(y)} targets of the calib preset's sessions of seeds {seeds_text(sorted(data))} with their "
                       f"true extrinsic; robust cross-validated error {model.noise_db:.2f} dB")
        model.save(args.save_model)
        print(f"saved the energy model ({model.about}) to {args.save_model}")


if __name__ == "__main__":
    main()
