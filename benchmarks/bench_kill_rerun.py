#!/usr/bin/env python
"""Kill and rerun: ``ross sim``, ``ross labels`` and ``ross train`` SIGKILLed at random moments, then run again.

The three commands: ``ross sim`` of a small twin with ``export=rosbag2`` (the bags too);
``ross labels`` on its output; ``ross train`` whose ``prepare_data()`` generates and labels the
same twin (then validates the untrained model; its data folder is compared). For each moment the command (a process group: its workers die with it) is killed after a
random delay in ``[0, T]`` (``T``: the uninterrupted run's wall time, or the last run's that ended
before its kill: load changes), then run again to the end. The result must equal the uninterrupted run's (every file of the twin byte for byte; every
HDF5 dataset and attribute, ``splits.yaml`` and the fidelity of ``labels_report.json``) and no
temporary file may be left. Then two runs are started on one fresh output at once: both must
succeed (one waits for the other's lock; a training waits at the twin's and the labels' locks)\nwith the same result.

    python benchmarks/bench_kill_rerun.py --moments 20 [--seed 0] [--work DIR]

``tests/test_kill_rerun.py`` runs the same at 5 moments (slow).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: a small twin: two sequences of 3 scans (about 2 s of work on one core, plus the imports),
#: also written as ROS 2 bags (the bag writer's atomicity is under test too)
SIM = ["preset=quick", "progress=false", "sequences.radar_scans=[3,3]", "lidar.columns=256", "workers=2",
       "export=rosbag2"]
LABELS = ["progress=false", "workers=2"]
#: a training run whose prepare_data() generates the same small twin and labels it (nominal
#: extrinsic: the calibrated one would first simulate a calibration session, minutes), then
#: validates the untrained model: the data folder it leaves is what is compared
TRAIN = ["train=false", "logger=none", "trainer=cpu", "data.generate.sim.preset=quick",
         "data.generate.sim.overrides=['sequences.radar_scans=[3,3]','lidar.columns=256','progress=false','workers=2']",
         "data.generate.source.extrinsics=nominal", "data.generate.progress=false"]
LOCKS = (".sim.lock", ".labels.lock")


def command(name: str, args: list[str]) -> list[str]:
    return [sys.executable, "-m", "ross.cli", name, *args]


def environment() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}


def run(cmd: list[str]) -> float:
    """Run ``cmd`` to the end (it must succeed); its wall time in seconds."""
    t0 = time.perf_counter()
    res = subprocess.run(cmd, env=environment(), capture_output=True, text=True, timeout=900)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({res.returncode}):\n{res.stderr[-3000:]}")
    return time.perf_counter() - t0


def kill_after(cmd: list[str], delay_s: float) -> int | None:
    """Start ``cmd`` in its own process group and SIGKILL the group after ``delay_s``; its exit
    code when it finished first, else None."""
    proc = subprocess.Popen(cmd, env=environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        return proc.wait(timeout=delay_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return None


def _h5_digest(path: Path) -> str:
    """Every dataset and attribute; of the ``config`` attribute not its ``hash``, which includes the
    raw files' modification times (a freshly generated twin has other ones, by nature)."""
    h = hashlib.sha256()
    with h5py.File(path, "r") as f:
        for key in sorted(f.attrs):
            value = f.attrs[key]
            if key == "config":
                value = json.dumps({k: v for k, v in json.loads(value).items() if k != "hash"}, sort_keys=True)
            h.update(f"{key}={value!r}".encode())
        def visit(name: str, obj) -> None:
            if isinstance(obj, h5py.Dataset):
                h.update(name.encode())
                h.update(np.ascontiguousarray(obj[()]).tobytes())
        f.visititems(visit)
    return h.hexdigest()


def snapshot(folder: Path) -> dict[str, str]:
    """``relative path -> digest`` of every file: HDF5 by content, ``labels_report.json`` by its
    fidelity (its per-sequence timings differ by nature), everything else byte for byte."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or p.name in LOCKS:
            continue
        rel = str(p.relative_to(folder))
        if p.suffix == ".h5":
            out[rel] = _h5_digest(p)
        elif p.name == "labels_report.json":
            out[rel] = json.dumps(json.loads(p.read_text())["overall_cls3"], sort_keys=True)
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def temporaries(folder: Path) -> list[str]:
    from ross.fileio import TEMPORARY

    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*") if TEMPORARY.match(p.name))


def compare(name: str, got: Path, want: dict[str, str]) -> list[str]:
    """What differs between ``got`` and the reference snapshot, and the temporaries left."""
    have = snapshot(got)
    problems = [f"{name}: missing {k}" for k in sorted(set(want) - set(have))]
    problems += [f"{name}: extra {k}" for k in sorted(set(have) - set(want))]
    problems += [f"{name}: differs {k}" for k in sorted(set(want) & set(have)) if want[k] != have[k]]
    problems += [f"{name}: temporary {t}" for t in temporaries(got)]
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moments", type=int, default=20, help="kills per command")
    ap.add_argument("--seed", type=int, default=0, help="seeds the kill moments")
    ap.add_argument("--work", type=Path, default=None, help="scratch folder (default: a temporary one)")
    args = ap.parse_args(argv)
    return report(kill_and_rerun(args.moments, args.seed, args.work))


def prepare_stage(data_dir: Path) -> str:
    """Where a killed training was in its ``prepare_data()``, from what it left: ``before`` (no data
    folder yet), ``sim`` (the twin being generated), ``labels`` (labels being generated), ``after``."""
    twin = data_dir / "twin" / "quick"
    if (twin / "h5" / "labels_report.json").is_file():
        return "after"
    return "labels" if (twin / "h5").exists() else "sim" if (twin / "raw").exists() else "before"


def cases(ref_twin: Path) -> dict[str, tuple]:
    """``name -> (command for an output folder, the folder of it to compare)``."""
    return {
        "sim": (lambda out: command("sim", [*SIM, f"out_dir={out}"]), lambda out: out),
        "labels": (lambda out: command("labels", [f"raw_dir={ref_twin}", f"out_dir={out}", *LABELS]), lambda out: out),
        "train": (lambda out: command("train", [*TRAIN, f"paths.data_dir={out}/data", f"hydra.run.dir={out}/run"]),
                  lambda out: out / "data"),
    }


def kill_and_rerun(moments: int, seed: int = 0, work: Path | None = None) -> dict:
    """Run the whole check; returns the measurements and the problems found (none when it holds)."""
    rng = random.Random(seed)
    work = Path(tempfile.mkdtemp(prefix="kill_rerun_")) if work is None else work
    work.mkdir(parents=True, exist_ok=True)
    ref_twin = work / "ref_sim"
    results: dict = {"kills": [], "problems": []}
    want, limit = {}, {}
    for name, (make, data) in cases(ref_twin).items():  # sim first: labels reads its output
        out = work / f"ref_{name}"
        limit[name] = results[f"{name}_s"] = run(make(out))
        want[name] = snapshot(data(out))
    for k in range(moments):
        for name, (make, data) in cases(ref_twin).items():
            out = work / f"{name}_{k:02d}"
            delay = rng.uniform(0.0, limit[name])
            t0 = time.perf_counter()
            finished = kill_after(make(out), delay)
            if finished is not None:  # it ended first: the machine got faster, the window follows it
                limit[name] = time.perf_counter() - t0
            left = len(temporaries(out)) if out.exists() else 0
            stage = prepare_stage(data(out)) if name == "train" else None
            run(make(out))
            results["kills"].append({"command": name, "delay_s": round(delay, 2), "finished_first": finished is not None,
                                     "temporaries_after_kill": left, "stage": stage})
            results["problems"] += compare(f"{name} killed at {delay:.2f} s", data(out), want[name])
            shutil.rmtree(out)
    for name, (make, data) in cases(ref_twin).items():
        out = work / f"{name}_twice"
        cmds = [make(out), make(out)]
        if name == "train":  # two trainings on one data folder, each with its own run folder
            cmds[1] = [c.replace(f"{out}/run", f"{out}/run2") for c in cmds[1]]
        procs = [subprocess.Popen(c, env=environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                 for c in cmds]
        outs = [p.communicate(timeout=900)[0] for p in procs]
        codes = [p.returncode for p in procs]
        results[f"{name}_twice"] = {"exit_codes": codes, "waited": sum("waiting for another run" in o for o in outs)}
        if codes != [0, 0]:
            results["problems"].append(f"{name} twice at once: exit codes {codes}: {outs[0][-500:]} {outs[1][-500:]}")
        results["problems"] += compare(f"{name} twice at once", data(out), want[name])
    shutil.rmtree(work, ignore_errors=True)
    return results


def report(results: dict) -> int:
    kills = results["kills"]
    for name in ("sim", "labels", "train"):
        mine = [k for k in kills if k["command"] == name]
        cut = [k for k in mine if not k["finished_first"]]
        print(f"{name}: uninterrupted {results[f'{name}_s']:.1f} s; {len(mine)} kills ({len(cut)} before the end, "
              f"{sum(k['temporaries_after_kill'] > 0 for k in cut)} of them left temporary files, removed by the rerun); "
              f"two at once: exit {results[f'{name}_twice']['exit_codes']}, runs that waited for the other's lock: "
              f"{results[f'{name}_twice']['waited']}")
    stages = [k["stage"] for k in kills if k["command"] == "train"]
    print("train kills by where prepare_data() was: " + ", ".join(f"{s} {stages.count(s)}"
                                                                   for s in ("before", "sim", "labels", "after")))
    print("kill moments (s):", ", ".join(f"{k['command']} {k['delay_s']}" for k in kills))
    for p in results["problems"]:
        print("PROBLEM:", p)
    print("result:", "every rerun equals the uninterrupted run, no temporary file left" if not results["problems"]
          else f"{len(results['problems'])} problems")
    return 1 if results["problems"] else 0


if __name__ == "__main__":
    sys.exit(main())
