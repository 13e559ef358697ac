"""Label generation fanned out over Hydra's launchers: one job per sequence.

    ross labels -m raw_dir=R out_dir=O [hydra/launcher=joblib|submitit_slurm ...] [key=value ...]

This process first makes what every job needs, once (the twin's recording and its calibration,
:func:`~ross.datasets.labelgen.prepare.prepare_inputs`), and lists the sequences (``sequences=``
or all of ``raw_dir``). Hydra's multirun then launches a job per sequence with the same overrides
(``fan_out_job=true``): on the basic launcher one after another here, on ``joblib`` in local
processes, on ``submitit_slurm`` as SLURM jobs. Each job is a plain run of its one sequence:
atomic and resumable as ever, under a shared lock of ``out_dir`` and its sequence's own lock.
When every job has ended, this process runs the plain command once more: it finds every file
fresh and writes ``splits.yaml`` and ``labels_report.json`` over all of them. A failed job stops
the merge; rerunning the same command rebuilds only what is missing.

Hydra's own files (each job's config and log; submitit's job files) go to
``<out_dir>/.fan_out/`` unless ``hydra.sweep.dir`` is given.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ross.errors import RossConfigError

MULTIRUN_FLAGS = ("-m", "--multirun")


def is_multirun(argv: list[str]) -> bool:
    """True when ``argv`` asks for a fan-out (``-m`` / ``--multirun``)."""
    return any(a in MULTIRUN_FLAGS for a in argv)


def _is_hydra_override(arg: str) -> bool:
    return arg.lstrip("+~").startswith(("hydra/", "hydra."))


def _quoted(name: str) -> str:
    return "'" + name.replace("\\", "\\\\").replace("'", "\\'") + "'"


def sequence_sweep(names: list[str]) -> str:
    """The override that gives each job one sequence: ``sequences=choice(['a'],['b'])``."""
    return "sequences=choice(" + ",".join(f"[{_quoted(n)}]" for n in names) + ")"


def job_overrides(argv: list[str], full: Mapping[str, Any], names: list[str]) -> list[str]:
    """The jobs' command line: the user's overrides, the sequence sweep, what the preparation
    decided (the calibration file the twin's ``calibrated`` extrinsics became) and Hydra's folder."""
    user = [a for a in argv if a not in MULTIRUN_FLAGS and not a.lstrip("+~").startswith("sequences=")]
    out = [*user, sequence_sweep(names), "fan_out_job=true", "progress=false", "workers=1", "sim.preset=null"]
    extrinsics = (full.get("source") or {}).get("extrinsics")
    if extrinsics is not None:
        out.append(f"source.extrinsics={_quoted(str(extrinsics))}")
    if not any(a.lstrip("+~").startswith("hydra.sweep.dir=") for a in user):
        out.append(f"hydra.sweep.dir={_quoted(str(Path(full['out_dir']) / '.fan_out'))}")
    return out


def run_job(cfg: Any) -> None:
    """A Hydra job of the fan-out: label its sequence (``cfg``: the composed labels config)."""
    from ross.datasets.labelgen.config import check_known_keys, to_plain
    from ross.datasets.labelgen.runner import generate_labels

    plain = to_plain(cfg)
    check_known_keys(plain)
    generate_labels(plain)


def fan_out(argv: list[str]) -> tuple[Path, dict[str, Any]]:
    """``ross labels -m ARGS``: prepare, launch one job per sequence, merge; the plain run's result."""
    from ross.commands.hydra_program import run_program
    from ross.datasets.labelgen.config import compose_labels
    from ross.datasets.labelgen.prepare import prepare_inputs
    from ross.datasets.labelgen.runner import generate_labels, open_source

    plain_args = [a for a in argv if a not in MULTIRUN_FLAGS and not _is_hydra_override(a)]
    full = prepare_inputs(compose_labels(plain_args))
    if full.get("fan_out_job"):
        raise RossConfigError("fan_out_job is set by `ross labels -m` for its own jobs; leave it out")
    names = [str(s) for s in full.get("sequences") or open_source(full).sequences()]
    if not names:
        raise RossConfigError(f"raw_dir={full['raw_dir']}: no sequences to fan out")
    code = run_program("labels", run_job, "labels", ["--multirun", *job_overrides(argv, full, names)])
    if code != 0:
        raise RossConfigError(f"ross labels -m: a job failed (exit {code}); its log is under "
                              f"{Path(full['out_dir']) / '.fan_out'}; rerun the same command to build what is missing")
    return generate_labels(full)  # every file fresh now: splits.yaml and the report over all of them


__all__ = ["fan_out", "is_multirun", "job_overrides", "run_job", "sequence_sweep"]
