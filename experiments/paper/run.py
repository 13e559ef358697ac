#!/usr/bin/env python
"""The ROSS paper's whole study as one command: data, baselines, intensity, 6 configurations × seeds,
figures and ``experiments/paper/README.md``.

    python experiments/paper/run.py [--preset study] [--seeds 0 1 2] [--recipe study_cpu]
        [--out outputs/paper] [--data-dir DIR] [--dry-run] [--report-only] [--note TEXT] [-- hydra overrides]

Hydra overrides after ``--`` go to every training (``-- trainer.max_steps=2``). Steps whose
output exists are skipped; see :mod:`ross.analysis.study` (steps) and
:mod:`ross.analysis.study_report` (tables, findings, README).
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
import time
from pathlib import Path

from ross.analysis import study as st
from ross.analysis import study_report as sr
from ross.analysis.plots import plot_confusion_grid
from ross.errors import RossError
from ross.fileio import write_text


def parse_args(argv: list[str]) -> tuple[argparse.Namespace, st.StudySettings]:
    p = argparse.ArgumentParser(prog="experiments/paper/run.py", description=__doc__.splitlines()[0])
    p.add_argument("--preset", default="study", help="twin preset (conf/sim/preset/<name>.yaml); default study")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="training seeds (default 0 1 2)")
    p.add_argument("--recipe", default="study_cpu",
                   help="conf/experiment/<recipe>.yaml for every training; 'none' = the default config")
    p.add_argument("--out", type=Path, help="study folder: runs, baselines, intensity (default <repo>/outputs/paper)")
    p.add_argument("--data-dir", type=Path, help="paths.data_dir (default $ROSS_DATA_DIR or <repo>/data)")
    p.add_argument("--readme-dir", type=Path,
                   help="where README.md, the figures and results.csv/json go (default <repo>/experiments/paper)")
    p.add_argument("--split", default="val", help="split the baselines are evaluated on")
    p.add_argument("--dry-run", action="store_true", help="list every step and exit")
    p.add_argument("--report-only", action="store_true", help="run nothing: figures and README from what exists")
    p.add_argument("--note", action="append", default=[],
                   help="a sentence for the README's notes, e.g. what the step records cannot know (repeatable)")
    p.add_argument("overrides", nargs="*", help="Hydra overrides for every training (after --)")
    args = p.parse_args(argv)
    recipe = None if args.recipe in ("", "none", "null") else args.recipe
    given = {k: v.expanduser().resolve() for k, v in (("out_dir", args.out), ("data_dir", args.data_dir),
                                                       ("readme_dir", args.readme_dir)) if v is not None}
    settings = st.StudySettings(preset=args.preset, seeds=tuple(args.seeds), recipe=recipe,
                                overrides=tuple(args.overrides), split=args.split, **given)
    return args, settings


def run_steps(steps: list[st.Step]) -> list[str]:
    """Run every command step not done; returns the failures (one line each)."""
    machine = st.machine_info()
    failures = []
    todo = [s for s in steps if s.argv is not None and not s.done]
    for i, step in enumerate(todo, 1):
        print(f"[{i}/{len(todo)}] {'restart' if step.fresh_dir else 'run'} {step.command()}", flush=True)
        record = st.execute(step, machine)
        ok = record["rc"] == 0 and (step.kind != "train" or (step.out_dir / "results.json").is_file())
        state = "ok" if ok else f"FAILED rc={record['rc']}"
        print(f"    {state} in {record['wall_s']:.1f} s  (log {st.rel(step.log)})", flush=True)
        if not ok:
            failures.append(f"{step.name}: rc {record['rc']}, log {st.rel(step.log)}")
            print(st.log_tail(step.log, 10), flush=True)
            if step.kind == "data":  # nothing after it can run
                break
    return failures


def write_outputs(settings: st.StudySettings, steps: list[st.Step], invocation: str,
                  notes: list[str] | None = None) -> Path:
    """Figures beside the README, results.csv/json of every run, then the README."""
    out = st.absolute(settings.readme_dir)
    out.mkdir(parents=True, exist_ok=True)
    study = sr.collect_study(st.absolute(settings.out_dir))
    figures, notes = [], list(notes or [])
    intensity_png = st.intensity_dir(settings) / "intensity.png"
    if intensity_png.is_file():
        shutil.copyfile(intensity_png, out / "fig5_intensity.png")
        figures.append("fig5_intensity.png")
    docs = sr.pooled_docs(study)
    if docs:
        plot_confusion_grid(docs, out / "fig6_confusion.png")
        figures.append("fig6_confusion.png")
    rows = sr.run_rows(study)
    if rows:
        write_text(out / "results.csv", sr.to_csv(rows))
        write_text(out / "results.json", json.dumps(sr.summary(study), indent=2) + "\n")
    ctx = sr.ReadmeContext(preset=settings.preset, recipe=settings.recipe, seeds=settings.seeds,
                           invocation=invocation, commands=[s.command() for s in steps if s.argv is not None],
                           data=sr.data_summary(st.training_data_root(settings)), figures=figures, notes=notes)
    write_text(out / "README.md", sr.render_readme(study, ctx))
    return out / "README.md"


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args, settings = parse_args(argv)
    invocation = shlex.join(["python", "experiments/paper/run.py", *argv])
    try:
        steps = st.plan_study(settings)
        if args.dry_run:
            print(st.format_plan(steps))
            return 0
        t0 = time.perf_counter()
        failures = []
        if not args.report_only:
            st.check_settings(settings)
            st.check_study_folder(settings)
            failures = run_steps(steps)
        readme = write_outputs(settings, steps, invocation, args.note)
    except RossError as e:
        print(f"run.py: error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {st.rel(readme)} in {time.perf_counter() - t0:.0f} s")
    for line in failures:
        print(f"failed: {line}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
