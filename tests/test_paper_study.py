"""experiments/paper/run.py and ross.analysis.study(_report): the plan, resuming, seeds aggregated,
the findings' verdicts and the README, on hand-made results.json files (no training)."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from ross.analysis import study as st
from ross.analysis import study_report as sr

ROOT = Path(__file__).resolve().parents[1]


def load_runner():
    spec = importlib.util.spec_from_file_location("paper_run", ROOT / "experiments" / "paper" / "run.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def settings(tmp_path: Path, seeds=(0, 1, 2), **kw) -> st.StudySettings:
    return st.StudySettings(out_dir=tmp_path / "out", data_dir=tmp_path / "data", readme_dir=tmp_path / "readme",
                            preset="quick", seeds=seeds, **kw)


def write_doc(folder: Path, experiment: str, iou: dict[str, float], miou: float | None = None,
              macc: float = 0.6) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    names = list(iou)
    k = len(names)
    doc = {"experiment": experiment, "classes": names, "iou": iou, "acc": iou,
           "miou": sum(iou.values()) / k if miou is None else miou, "macc": macc, "aacc": 0.8,
           "confusion_matrix": [[10 if i == j else 1 for j in range(k)] for i in range(k)], "split": "val",
           "checkpoint": None, "config": {}}
    (folder / "results.json").write_text(json.dumps(doc))


def write_runs(out: Path, config: str, ious: list[dict[str, float]], wall_s: float = 12.0) -> None:
    for seed, iou in enumerate(ious):
        d = out / "runs" / config / f"seed{seed}"
        write_doc(d, config, iou)
        (d / "run.json").write_text(json.dumps({"kind": "train", "wall_s": wall_s, "rc": 0,
                                                "machine": {"cpu": "Test CPU", "cores": 2, "torch": "x", "gpus": []}}))


def cls3(values: list[float], ground=0.7, bushes=0.4) -> list[dict[str, float]]:
    """One Cls3 result per seed: obstacles IoU ``values`` (and thus the mIoU) varies."""
    return [{"ground": ground, "bushes": bushes, "obstacles": v} for v in values]


def full_study(out: Path, ch3_obstacles: list[float], ch1_obstacles: list[float]) -> None:
    write_runs(out, "ch1cls3", cls3(ch1_obstacles))
    write_runs(out, "ch3cls3", cls3(ch3_obstacles))
    for ch in ("ch1", "ch3"):
        write_runs(out, f"{ch}cls2_1", [{"ground": 0.8, "obstacles+bushes": 0.7 + d} for d in (0.0, 0.01, 0.02)])
        write_runs(out, f"{ch}cls2_2", [{"ground+bushes": 0.9, "obstacles": 0.6 + d} for d in (0.0, 0.01, 0.02)])
    for cls, names in sr.CLASS_NAMES.items():   # the first class is ground or ground+bushes
        write_doc(out / "baselines" / f"majority_{cls}", f"majority_{cls}", dict(zip(names, [0.8, 0.0, 0.0])))
        write_doc(out / "baselines" / f"threshold_{cls}", f"threshold_{cls}", dict(zip(names, [0.5, 0.1, 0.1])))
    (out / "intensity").mkdir(parents=True)
    (out / "intensity" / "intensity.json").write_text(json.dumps(
        {"pairs": {"ground vs bushes": {"overlap": 0.91, "bhattacharyya": 0.01},
                   "ground vs obstacles": {"overlap": 0.62, "bhattacharyya": 0.1}}}))


# ----------------------------------------------------------------------------- the plan

def test_dry_run_lists_every_step(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = load_runner()
    args = ["--dry-run", "--preset", "quick", "--out", str(tmp_path / "out"), "--data-dir", str(tmp_path / "data"),
            "--readme-dir", str(tmp_path / "readme"), "--seeds", "0", "1", "2", "--", "trainer.max_steps=2"]
    assert run.main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    train = [ln for ln in lines if "[train" in ln]
    assert len(train) == 18
    for config, (inp, cls) in st.CONFIGS.items():
        for seed in (0, 1, 2):
            assert sum(f"experiment=study_cpu input={inp} classes={cls} seed={seed} " in ln
                       and f"runs/{config}/seed{seed} " in ln and ln.endswith("trainer.max_steps=2") for ln in train) == 1
    baselines = [ln for ln in lines if "ross baseline " in ln]
    assert len(baselines) == 12
    assert sum("--cfar-kind os" in ln for ln in baselines) == 3 and sum(" majority " in ln for ln in baselines) == 3
    assert sum("ross analyze intensity --data" in ln for ln in lines) == 1
    data = [ln for ln in lines if "[data" in ln]
    assert len(data) == 1 and "python -m ross.analysis.study data experiment=study_cpu data=twin" in data[0]
    assert "data.generate.sim.preset=quick" in data[0] and "run (keeps fresh files)" in data[0]
    assert sum("[figure" in ln for ln in lines) == 2 and sum("[readme" in ln for ln in lines) == 1
    assert lines[-1].startswith("35 steps (1 data, 12 baseline, 1 intensity, 18 train, 2 figure, 1 readme)")
    assert not (tmp_path / "out").exists() and not (tmp_path / "readme").exists()


def test_plan_marks_done_and_killed_runs(tmp_path: Path) -> None:
    s = settings(tmp_path, seeds=(0,))
    write_doc(st.run_dir(s, "ch1cls3", 0), "ch1cls3", {"ground": 0.5, "bushes": 0.2, "obstacles": 0.1})
    killed = st.run_dir(s, "ch3cls3", 0)
    (killed / "checkpoints").mkdir(parents=True)
    write_doc(st.baseline_dir(s, "cfar_os_cls2_2"), "cfar_os_cls2_2", {"ground+bushes": 0.9, "obstacles": 0.1})
    steps = {x.name: x for x in st.plan_study(s)}
    assert steps["ch1cls3 seed0"].done and not steps["ch1cls3 seed0"].fresh_dir
    assert not steps["ch3cls3 seed0"].done and steps["ch3cls3 seed0"].fresh_dir
    assert steps["cfar_os_cls2_2"].done and not steps["cfar_ca_cls2_2"].done
    text = st.format_plan(list(steps.values()))
    assert "skip (done)" in next(ln for ln in text.splitlines() if "runs/ch1cls3/seed0" in ln)
    assert "restart" in next(ln for ln in text.splitlines() if "runs/ch3cls3/seed0" in ln)


def test_recipe_none_and_data_dir(tmp_path: Path) -> None:
    argv = st.train_argv(settings(tmp_path, recipe=None, overrides=("trainer.max_steps=2",)), "ch3cls2_1", 4)
    assert argv[:2] == ["python", "train.py"] and not any(a.startswith("experiment=") for a in argv)
    assert "input=ch3" in argv and "classes=cls2_1" in argv and "seed=4" in argv
    assert f"paths.data_dir={tmp_path / 'data'}" in argv and argv[-1] == "trainer.max_steps=2"


def test_execute_clears_a_killed_run_and_then_skips_it(tmp_path: Path) -> None:
    s = settings(tmp_path, seeds=(0,))
    d = st.run_dir(s, "ch1cls3", 0)
    d.mkdir(parents=True)
    (d / "stale.ckpt").write_text("half")
    script = ("import json, pathlib, sys; print('training'); "
              "pathlib.Path(sys.argv[1], 'results.json').write_text(json.dumps({'ok': 1}))")
    step = st.Step("train", "ch1cls3 seed0", ["python", "-c", script, str(d)], d, done=False, log=d / st.RUN_LOG,
                   fresh_dir=True, info={"config": "ch1cls3", "seed": 0})
    record = st.execute(step, machine={"cpu": "test"})
    assert record["rc"] == 0 and record["wall_s"] >= 0 and record["config"] == "ch1cls3"
    assert not (d / "stale.ckpt").exists() and (d / "results.json").is_file()
    log = (d / "run.log").read_text()
    assert log.startswith("$ python -c") and "training" in log
    assert json.loads((d / "run.json").read_text())["machine"] == {"cpu": "test"}
    again = next(x for x in st.plan_study(s) if x.name == "ch1cls3 seed0")
    assert again.done and st.execute(again) == {"skipped": True}


def test_data_step_uses_the_training_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from h5_fixtures import write_dataset

    h5 = write_dataset(tmp_path / "h5", n=2, size_px=16)
    assert st.main(["data", "data=h5", f"data.root={h5}"]) == 0
    assert capsys.readouterr().out.strip() == f"training data: {h5}"
    (h5 / "seq02.h5").unlink()
    assert st.main(["data", "data=h5", f"data.root={h5}"]) == 2
    s = settings(tmp_path, recipe=None, overrides=(f"data.root={h5}",))
    assert st.training_data_root(s) == h5                             # the baselines read the trainings' data
    assert f"--data {h5} " in next(x for x in st.plan_study(s) if x.kind == "baseline").command()
    assert st.training_data_root(settings(tmp_path, recipe="no_such_recipe")) == tmp_path / "data/twin/quick/h5"
    with pytest.raises(st.RossConfigError, match="train.py"):
        st.training_data_root(settings(tmp_path, recipe=None, overrides=("data.no_such_key.x=1",)))


def test_a_study_folder_keeps_its_settings(tmp_path: Path) -> None:
    st.check_study_folder(settings(tmp_path, seeds=(0,)))
    st.check_study_folder(settings(tmp_path, seeds=(0, 1, 2, 3)))     # more seeds: the same study
    with pytest.raises(st.RossConfigError, match="use another --out"):
        st.check_study_folder(settings(tmp_path, recipe="paper_gpu"))


# ----------------------------------------------------------------------------- statistics and findings

def test_stat_mean_std_and_welch() -> None:
    a = sr.Stat((0.50, 0.52, 0.51))
    assert a.n == 3 and a.mean == pytest.approx(0.51) and a.std == pytest.approx(0.01)
    assert a.fmt() == "51.00 ± 1.00" and sr.Stat((0.5,)).fmt() == "50.00" and sr.Stat(()).fmt() == "–"
    c = sr.Comparison(a, sr.Stat((0.40, 0.42, 0.41)))
    assert c.delta == pytest.approx(0.10) and c.clear
    t, df = c.welch()
    assert t == pytest.approx(0.10 / (0.01 * (2 / 3) ** 0.5)) and df == pytest.approx(4.0)
    assert sr.Comparison(a, sr.Stat((0.4,))).clear is None          # one seed: no spread
    assert sr.Comparison(a, sr.Stat((0.4,), exact=True)).clear      # a deterministic baseline
    assert sr.Comparison(sr.Stat((0.3, 0.3)), sr.Stat((0.4,), exact=True)).welch()[0] == -math.inf


def verdicts(out: Path) -> dict[str, str]:
    return {f.key: f.verdict for f in sr.findings(sr.collect_study(out))}


def test_planted_ch3_gain_holds(tmp_path: Path) -> None:
    full_study(tmp_path, ch3_obstacles=[0.30, 0.33, 0.36], ch1_obstacles=[0.10, 0.12, 0.14])
    v = verdicts(tmp_path)
    assert v == {"a": sr.HOLDS, "b": sr.HOLDS, "c": sr.HOLDS, "d": sr.HOLDS}
    study = sr.collect_study(tmp_path)
    assert study.configs["ch3cls3"].metric("miou").fmt() == "47.67 ± 1.00"
    d = sr.finding_no_threshold(study)
    assert "ground–bushes 0.91, Bhattacharyya 0.010" in d.evidence and "ground–obstacles 0.62" in d.evidence


def test_overlapping_results_are_inconclusive(tmp_path: Path) -> None:
    full_study(tmp_path, ch3_obstacles=[0.10, 0.30, 0.20], ch1_obstacles=[0.15, 0.19, 0.17])
    assert verdicts(tmp_path)["a"] == sr.UNSURE


def test_reversed_and_single_seed(tmp_path: Path) -> None:
    full_study(tmp_path / "rev", ch3_obstacles=[0.10, 0.11, 0.12], ch1_obstacles=[0.30, 0.31, 0.32])
    assert verdicts(tmp_path / "rev")["a"] == sr.FAILS
    full_study(tmp_path / "one", ch3_obstacles=[0.30], ch1_obstacles=[0.10])
    assert verdicts(tmp_path / "one")["a"] == sr.UNSURE
    assert "fewer than 2 seeds" in sr.finding_ch3_vs_ch1(sr.collect_study(tmp_path / "one")).evidence


def test_ranking_and_threshold_that_works(tmp_path: Path) -> None:
    full_study(tmp_path, ch3_obstacles=[0.30, 0.33, 0.36], ch1_obstacles=[0.10, 0.12, 0.14])
    for ch in ("ch1", "ch3"):   # obstacles above bushes, clearly: obstacles are not the hardest
        write_runs(tmp_path, f"{ch}cls3", cls3([0.50, 0.51, 0.52], bushes=0.2))
    for cls, names in sr.CLASS_NAMES.items():   # a threshold as good as any model
        write_doc(tmp_path / "baselines" / f"threshold_{cls}", f"threshold_{cls}", {n: 0.95 for n in names})
    v = verdicts(tmp_path)
    assert v["c"] == sr.FAILS and v["d"] == sr.FAILS


def test_empty_study_is_inconclusive_everywhere(tmp_path: Path) -> None:
    found = sr.findings(sr.collect_study(tmp_path))
    assert [f.verdict for f in found] == [sr.UNSURE] * 4
    # the same rules on the paper's own numbers: (a) and (b) hold by order; (c) does not (its Ch3Cls3 has
    # bushes above ground, its Ch1Cls3 obstacles above bushes)
    assert "(holds by order)" in found[0].paper and "(holds by order)" in found[1].paper
    assert "(does not hold by order)" in found[2].paper


def test_intensity_pairs_read_what_ross_analyze_writes() -> None:
    from ross.analysis.intensity import PAIRS, PANELS, intensity_report

    hists = {name: np.bincount([1000 * (i + 1)] * 5, minlength=65536) for i, name in enumerate(PANELS)}
    doc = json.loads(json.dumps(intensity_report(hists)))
    pairs = sr.intensity_pairs(doc)
    assert set(pairs) == set(PAIRS) and all(set(v) == {"overlap", "bhattacharyya"} for v in pairs.values())
    assert pairs["ground", "bushes"]["overlap"] == 0.0  # disjoint planted histograms
    assert sr.intensity_pairs(None) == {}


# ----------------------------------------------------------------------------- README

def test_readme_table_marks_the_paper(tmp_path: Path) -> None:
    full_study(tmp_path, ch3_obstacles=[0.30, 0.33, 0.36], ch1_obstacles=[0.10, 0.12, 0.14])
    study = sr.collect_study(tmp_path)
    text = sr.render_readme(study, sr.ReadmeContext(preset="quick", recipe="study_cpu", seeds=(0, 1, 2),
                                                    invocation="python experiments/paper/run.py"))
    rows = [ln for ln in text.splitlines() if ln.startswith("| Ch3Cls3 |")]
    assert rows[0].startswith("| Ch3Cls3 | ours (twin) | 3 | 70.00 ± 0.00 | 40.00 ± 0.00 | 33.00 ± 3.00 "
                              "| 47.67 ± 1.00 |")
    assert rows[0].endswith("| +21.00 vs majority_cls3 (> std) |")
    assert rows[1] == "| Ch3Cls3 | *paper (real data)* | 1 | *52.11* | *53.00* | *46.67* | *50.60* | *66.95* | – |"
    assert ("| Ch1Cls2-1 | *paper (real data)* | 1 | *60.55* | *61.94* (obstacles+bushes) "
            "| *61.94* (obstacles+bushes) |") in text
    assert "| threshold_cls3 | Cls3 | 50.00 | 10.00 | 10.00 | 23.33 | 60.00 |" in text
    assert "n = 3 seeds per configuration" in text and "5940 radar frames" in text
    assert "**(a) Ch3 beats Ch1 on three classes (mIoU, Ch3Cls3 vs Ch1Cls3): holds.**" in text
    assert "Test CPU, 2 cores usable" in text and "Total wall time 0:03:36" in text


def test_report_only_writes_readme_and_results(tmp_path: Path) -> None:
    full_study(tmp_path / "out", ch3_obstacles=[0.30, 0.33, 0.36], ch1_obstacles=[0.10, 0.12, 0.14])
    run = load_runner()
    args = ["--report-only", "--preset", "quick", "--out", str(tmp_path / "out"), "--data-dir", str(tmp_path / "data"),
            "--readme-dir", str(tmp_path / "readme")]
    assert run.main(args) == 0
    readme = (tmp_path / "readme" / "README.md").read_text()
    assert "## Which of the paper's findings hold here" in readme
    assert "python experiments/paper/run.py --report-only" in readme
    rows = (tmp_path / "readme" / "results.csv").read_text().splitlines()
    assert len(rows) == 1 + 18 + 6 and rows[0].startswith("kind,experiment,seed,split,iou_ground")
    summary = json.loads((tmp_path / "readme" / "results.json").read_text())
    assert summary["configurations"]["ch3cls3"]["n"] == 3 and summary["findings"][0]["verdict"] == sr.HOLDS


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
