"""The ROSS paper's whole study as one list of steps: data, baselines, intensity, trainings, figures.

:func:`plan_study` turns :class:`StudySettings` into :class:`Step` s, each a command line (or an
in-process action) with the folder it writes and whether that output is already there;
:func:`execute` runs one step: a training whose folder exists without ``results.json`` (a
killed run) is cleared and run again from the start, its output goes to ``run.log`` in its
folder and ``run.json`` beside it records the command, exit code, wall time and machine.

Layout below ``StudySettings.out_dir`` (default ``outputs/paper``)::

    data/data.{log,json}                the data step (the HDF5 folder itself is the trainings' data.root)
    baselines/<experiment>/             ross baseline ...  -> results.json (majority_cls3, cfar_ca_cls2_1, ...)
    intensity/                          ross analyze intensity -> intensity.json, intensity.png
    runs/<config>/seed<s>/              python train.py ... -> results.json, confusion.png, run.log, run.json

The tables, findings and README are :mod:`ross.analysis.study_report`.
"""

from __future__ import annotations

import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from ross.config import CONF_DIR, project_root
from ross.errors import RossConfigError
from ross.fileio import read_yaml, write_text

ROOT = project_root()  # the checkout (experiments/paper runs train.py there)
#: the six configurations of Table 1, in its order: name -> (input, classes)
CONFIGS: dict[str, tuple[str, str]] = {
    "ch1cls3": ("ch1", "cls3"), "ch3cls3": ("ch3", "cls3"),
    "ch1cls2_1": ("ch1", "cls2_1"), "ch3cls2_1": ("ch3", "cls2_1"),
    "ch1cls2_2": ("ch1", "cls2_2"), "ch3cls2_2": ("ch3", "cls2_2"),
}
CLASS_SETS = ("cls3", "cls2_1", "cls2_2")
#: the baselines: (``ross baseline`` method, its ``--cfar-kind`` or None, the experiment name's prefix)
BASELINES: tuple[tuple[str, str | None, str], ...] = (
    ("majority", None, "majority"), ("threshold", None, "threshold"),
    ("cfar", "ca", "cfar_ca"), ("cfar", "os", "cfar_os"),
)
RUN_LOG = "run.log"
RUN_INFO = "run.json"
STUDY_INFO = "study.json"
KINDS = ("data", "baseline", "intensity", "train", "figure", "readme")


@dataclass
class StudySettings:
    """What the study runs on and where it writes (paths may be relative to the repository root)."""

    out_dir: Path = Path("outputs/paper")
    preset: str = "study"
    seeds: Sequence[int] = (0, 1, 2)
    recipe: str | None = "study_cpu"
    data_dir: Path | None = None          # paths.data_dir; None = $ROSS_DATA_DIR or <repo>/data
    overrides: Sequence[str] = ()         # extra Hydra overrides for every training
    split: str = "val"                    # the split the baselines are evaluated on
    readme_dir: Path = Path("experiments/paper")

    @property
    def data_root(self) -> Path:
        if self.data_dir is not None:
            return Path(self.data_dir)
        return Path(os.environ.get("ROSS_DATA_DIR") or ROOT / "data")

    @property
    def h5_dir(self) -> Path:
        return self.data_root / "twin" / self.preset / "h5"


@dataclass
class Step:
    """One thing the study does: ``argv`` (None: done in-process by the runner) writing ``out_dir``."""

    kind: str
    name: str
    argv: list[str] | None
    out_dir: Path
    done: bool
    what: str = ""                         # in-process steps: what is written
    log: Path | None = None                # where the command's stdout+stderr go
    fresh_dir: bool = False                # clear out_dir before running (a killed training)
    info: dict[str, Any] = field(default_factory=dict)

    def command(self) -> str:
        """The command line as a user would type it (paths relative to the repository)."""
        if self.argv is None:
            return f"(in-process) {self.what}"
        return shlex.join(self.argv)


def rel(path: str | Path) -> str:
    """``path`` relative to the repository root when it lies below it, else absolute."""
    p = Path(path).resolve() if Path(path).is_absolute() else (ROOT / path).resolve()
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def run_dir(settings: StudySettings, config: str, seed: int) -> Path:
    """The run folder of one configuration and seed: ``<out>/runs/<config>/seed<s>``."""
    return absolute(settings.out_dir) / "runs" / config / f"seed{seed}"


def baseline_dir(settings: StudySettings, experiment: str) -> Path:
    return absolute(settings.out_dir) / "baselines" / experiment


def intensity_dir(settings: StudySettings) -> Path:
    return absolute(settings.out_dir) / "intensity"


def absolute(path: str | Path) -> Path:
    """``path`` as given when absolute, else below the repository root (where every command runs)."""
    p = Path(path)
    return p if p.is_absolute() else ROOT / p


def h5_complete(folder: Path) -> bool:
    """True when ``folder`` holds ``splits.yaml`` and a ``<sequence>.h5`` for every sequence it names."""
    splits = folder / "splits.yaml"
    if not splits.is_file():
        return False
    names = [s for v in (read_yaml(splits) or {}).values() for s in (v or [])]
    return bool(names) and all((folder / f"{s}.h5").is_file() for s in names)


def train_argv(settings: StudySettings, config: str, seed: int) -> list[str]:
    """``python train.py [experiment=<recipe>] input=.. classes=.. seed=.. hydra.run.dir=.. data=twin ...``."""
    inp, cls = CONFIGS[config]
    data = data_overrides(settings)
    head = data[:1] if settings.recipe else []
    return ["python", "train.py", *head, f"input={inp}", f"classes={cls}", f"seed={seed}",
            f"hydra.run.dir={rel(run_dir(settings, config, seed))}", *data[len(head):]]


def data_overrides(settings: StudySettings) -> list[str]:
    """The training overrides that decide the data (``train.py`` config): recipe, twin preset, data dir."""
    argv = [f"experiment={settings.recipe}"] if settings.recipe else []
    argv += ["data=twin", f"data.generate.sim.preset={settings.preset}"]
    if settings.data_dir is not None:
        argv.append(f"paths.data_dir={rel(settings.data_root)}")
    return argv + list(settings.overrides)


def training_data_root(settings: StudySettings) -> Path:
    """``data.root`` of the trainings' config (the HDF5 folder). While the recipe or preset has no
    config file yet (a dry run), ``<data_dir>/twin/<preset>/h5``; any other failure to compose is an error."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from ross.config import compose

    try:
        return absolute(str(compose("train", data_overrides(settings)).data.root))
    except (HydraException, OmegaConfBaseException) as e:
        try:
            check_settings(settings)
        except RossConfigError:
            return settings.h5_dir
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise RossConfigError(f"train.py {' '.join(data_overrides(settings))}: {first}") from None


def prepare_data(overrides: Sequence[str]) -> Path:
    """Make the training data of ``python train.py <overrides>`` as its data module's
    ``prepare_data()`` does: ``ensure_dataset(data.generate)`` (the twin's raw recording when missing,
    then fresh HDF5 files; fresh ones are kept). Returns ``data.root``."""
    from omegaconf import OmegaConf

    from ross.config import compose
    from ross.datasets.labelgen import ensure_dataset

    cfg = compose("train", list(overrides))
    root = absolute(str(cfg.data.root))
    if cfg.data.get("generate") is not None:
        ensure_dataset(OmegaConf.to_container(cfg.data.generate, resolve=True))
    if not h5_complete(root):
        raise RossConfigError(f"{root}: no complete HDF5 folder (splits.yaml and one <sequence>.h5 per sequence)")
    print(f"training data: {root}")
    return root


def plan_study(settings: StudySettings) -> list[Step]:
    """Every step of the study in running order, each marked ``done`` when its output exists.

    Cheap steps come first (data, baselines, intensity), so a broken one shows in minutes; the
    trainings go seed by seed over the six configurations, so a partial study already has one
    result per configuration.
    """
    out = absolute(settings.out_dir)
    h5 = training_data_root(settings)
    # never "done": it always runs (seconds when the files are fresh), so that the baselines and
    # the intensity study read exactly the files the trainings will
    steps = [Step("data", "data", ["python", "-m", "ross.analysis.study", "data", *data_overrides(settings)],
                  h5, done=False, log=out / "data" / "data.log")]
    for cls in CLASS_SETS:
        for kind, cfar, prefix in BASELINES:
            exp = f"{prefix}_{cls}"
            d = baseline_dir(settings, exp)
            argv = ["ross", "baseline", kind, "--data", rel(h5), "--classes", cls, "--out", rel(d),
                    "--split", settings.split]
            if cfar:
                argv += ["--cfar-kind", cfar]
            steps.append(Step("baseline", exp, argv, d, done=(d / "results.json").is_file(), log=d / RUN_LOG))
    d = intensity_dir(settings)
    steps.append(Step("intensity", "intensity", ["ross", "analyze", "intensity", "--data", rel(h5), "--out", rel(d)],
                      d, done=(d / "intensity.json").is_file(), log=d / RUN_LOG))
    for seed in settings.seeds:
        for config in CONFIGS:
            d = run_dir(settings, config, seed)
            done = (d / "results.json").is_file()
            steps.append(Step("train", f"{config} seed{seed}", train_argv(settings, config, seed), d, done=done,
                              log=d / RUN_LOG, fresh_dir=not done and d.exists(),
                              info={"config": config, "seed": seed}))
    readme = absolute(settings.readme_dir)
    steps += [
        Step("figure", "fig5", None, readme, done=False,
             what=f"copy {rel(intensity_dir(settings) / 'intensity.png')} to {rel(readme / 'fig5_intensity.png')}"),
        Step("figure", "fig6", None, readme, done=False,
             what=f"{rel(readme / 'fig6_confusion.png')}: ross.analysis.plots.plot_confusion_grid of each "
                  "configuration's confusion matrix summed over its seeds"),
        Step("readme", "readme", None, readme, done=False,
             what=f"{rel(readme / 'README.md')}, results.csv, results.json (tables, findings, hardware, times)"),
    ]
    return steps


def format_plan(steps: Sequence[Step]) -> str:
    """The dry run: one line per step, ``run`` or ``skip (done)``, then a count."""
    lines = []
    for i, s in enumerate(steps, 1):
        state = "skip (done)" if s.done else ("restart" if s.fresh_dir else "run")
        if s.kind == "data":
            state = "run (keeps fresh files)"
        lines.append(f"{i:3d} [{s.kind:<9}] {state:<24} {s.command()}")
    todo = sum(not s.done for s in steps)
    counts = ", ".join(f"{sum(s.kind == k for s in steps)} {k}" for k in KINDS)
    lines.append(f"{len(steps)} steps ({counts}): {todo} to run, {len(steps) - todo} skipped")
    return "\n".join(lines)


def check_settings(settings: StudySettings) -> None:
    """Refuse a preset or recipe that has no config file, naming the ones there are."""
    if not (CONF_DIR / "sim" / "preset" / f"{settings.preset}.yaml").is_file():
        have = ", ".join(sorted(p.stem for p in (CONF_DIR / "sim" / "preset").glob("*.yaml")))
        raise RossConfigError(f"--preset {settings.preset}: no conf/sim/preset/{settings.preset}.yaml; presets: {have}")
    if settings.recipe and not (CONF_DIR / "experiment" / f"{settings.recipe}.yaml").is_file():
        have = ", ".join(sorted(p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")))
        raise RossConfigError(f"--recipe {settings.recipe}: no conf/experiment/{settings.recipe}.yaml; "
                              f"recipes: {have} (or --recipe none)")


def check_study_folder(settings: StudySettings) -> None:
    """Record what decides the results (preset, recipe, overrides, data dir, split) in
    ``<out>/study.json``; refuse a study folder made with other settings (more seeds are fine),
    so that resuming never mixes two studies in one table."""
    key = {"preset": settings.preset, "recipe": settings.recipe, "overrides": list(settings.overrides),
           "data_dir": None if settings.data_dir is None else str(absolute(settings.data_dir)), "split": settings.split}
    path = absolute(settings.out_dir) / STUDY_INFO
    if path.is_file():
        try:
            old = json.loads(path.read_text()).get("settings")
        except (OSError, json.JSONDecodeError, AttributeError):
            old = None
        if old != key:
            raise RossConfigError(f"{path}: this study folder was made with {old}, not {key}; "
                                  "use another --out (or remove the folder)")
        return
    write_text(path, json.dumps({"settings": key}, indent=2) + "\n")


def machine_info() -> dict[str, Any]:
    """CPU model (``/proc/cpuinfo``), cores usable by this process, torch version, GPUs if any."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    info: dict[str, Any] = {"cpu": cpu, "cores": cores, "python": platform.python_version(),
                            "platform": platform.platform(terse=True)}
    try:
        import torch

        info["torch"] = torch.__version__
        info["gpus"] = [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())] \
            if torch.cuda.is_available() else []
    except ImportError:  # pragma: no cover - torch is a dependency
        info["torch"], info["gpus"] = None, []
    return info


def _resolve(argv: list[str]) -> list[str]:
    """The process to start for a displayed command: this interpreter for ``python`` and ``ross``."""
    if argv[0] == "python":
        return [sys.executable, *argv[1:]]
    if argv[0] == "ross":
        return [sys.executable, "-m", "ross.cli", *argv[1:]]
    return list(argv)


def execute(step: Step, machine: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run a command step (not in-process ones); returns what ``run.json`` records.

    A done step is not run (``{"skipped": True}``). A training step whose folder exists without
    ``results.json`` is cleared first and trained from the start (no resume from ``last.ckpt``:
    simple and exact). stdout and stderr go to ``step.log``; ``run.json`` beside it records the
    command, exit code, start time, wall seconds and the machine.
    """
    if step.argv is None:
        raise ValueError(f"{step.name}: an in-process step has no command to execute")
    if step.done:
        return {"skipped": True}
    if step.kind == "train" and step.out_dir.exists():
        shutil.rmtree(step.out_dir)
    log = step.log or step.out_dir / RUN_LOG
    log.parent.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "HYDRA_FULL_ERROR": "1"}
    started = datetime.now(timezone.utc).isoformat(timespec="seconds")
    t0 = time.perf_counter()
    with open(log, "w") as f:
        f.write(f"$ {step.command()}\n")
        f.flush()
        rc = subprocess.run(_resolve(step.argv), cwd=ROOT, env=env, stdout=f, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    record = {"step": step.name, "kind": step.kind, "command": step.command(), "rc": rc, "started": started,
              "wall_s": round(wall, 2), "machine": machine if machine is not None else machine_info(), **step.info}
    write_text(log.with_name(RUN_INFO) if log.name == RUN_LOG else log.with_suffix(".json"),
               json.dumps(record, indent=2) + "\n")
    return record


def log_tail(path: Path, lines: int = 15) -> str:
    """The last ``lines`` lines of a log file ('' when it is missing)."""
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def main(argv: list[str] | None = None) -> int:
    """``python -m ross.analysis.study data [train.py overrides]``: the study's data step."""
    from ross.errors import RossError

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] != "data":
        print("usage: python -m ross.analysis.study data [train.py overrides ...]", file=sys.stderr)
        return 2
    try:
        prepare_data(argv[1:])
    except RossError as e:
        print(f"ross.analysis.study data: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
