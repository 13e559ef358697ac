"""`ross bench`: model costs measured as stated, runs joined by their model config, one table."""

from __future__ import annotations

import csv
import json

import pytest
import torch
from omegaconf import OmegaConf
from torch import nn

from ross.analysis.model_zoo import markdown_table, measure_cost, model_node, run_quality, zoo_rows
from ross.config import compose


def test_cost_of_one_convolution_is_counted_exactly():
    conv = nn.Conv2d(1, 3, 3, padding=1, bias=False)
    c = measure_cost(conv, "conv", in_channels=1, size_px=8, repeats=2, warmup=1, batch=4)
    assert c.params == 27
    assert c.gflops == pytest.approx(2 * 27 * 64 / 1e9)  # a multiply-add per weight per output pixel, counted 2
    assert c.latency_ms > 0 and c.throughput > 0 and c.threads == 1 and c.device == "cpu"
    assert c.peak_mib * 2**20 >= 3 * 64 * 4  # at least the float32 output
    before = torch.get_num_threads()
    assert measure_cost(conv, "conv", in_channels=1, size_px=8, threads=before + 1, repeats=1, warmup=0).threads \
        == before + 1 and torch.get_num_threads() == before  # the process's setting is left as it was


def _config(overrides: list[str]) -> dict:
    """The parts of a run's resolved config that results.json carries and the zoo reads."""
    cfg = compose("train", overrides)
    return {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("model", "input", "classes")} | {
        "data": {"root": str(cfg.data.root)}}


def _results(path, model: str, miou: float, data: str, input_name: str = "ch1") -> None:
    cfg = _config([f"model={model}", f"input={input_name}", "classes=cls3", f"data.root={data}"])
    path.mkdir(parents=True)
    (path / "results.json").write_text(json.dumps({"config": cfg, "miou": miou, "iou": {"ground": miou}}))


def test_runs_are_grouped_by_model_input_classes_and_data(tmp_path):
    _results(tmp_path / "a" / "s0", "deeplabv3_compact", 0.50, "/d/study/h5")
    _results(tmp_path / "a" / "s1", "deeplabv3_compact", 0.54, "/d/study/h5")
    _results(tmp_path / "b" / "s0", "deeplabv3_compact", 0.90, "/d/other/h5")
    _results(tmp_path / "c" / "s0", "lraspp", 0.40, "/d/study/h5", input_name="ch3")
    (tmp_path / "baseline").mkdir()
    (tmp_path / "baseline" / "results.json").write_text(json.dumps({"experiment": "majority_cls3", "miou": 0.2}))
    groups = {(q.model, q.input, q.data): q.summary() for q in run_quality(tmp_path)}
    assert set(groups) == {("deeplabv3_compact", "ch1", "/d/study/h5"), ("deeplabv3_compact", "ch1", "/d/other/h5"),
                           ("lraspp", "ch3", "/d/study/h5")}
    study = groups[("deeplabv3_compact", "ch1", "/d/study/h5")]
    assert study["n"] == 2 and study["miou"][0] == pytest.approx(0.52) and study["miou"][1] == pytest.approx(0.0283, abs=1e-4)
    # a run whose model differs from every config (here: another width) is not attributed to one
    node = model_node("deeplabv3_compact", "ch1", "cls3")
    assert node["width"] != 8
    cfg = _config(["model=deeplabv3_compact", "model.width=8", "data.root=/x"])
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "results.json").write_text(json.dumps({"config": cfg, "miou": 0.1}))
    assert sum(q.summary()["n"] for q in run_quality(tmp_path)) == 4
    rows = zoo_rows([measure_cost(nn.Conv2d(1, 3, 1), "deeplabv3_compact", in_channels=1, size_px=4, repeats=1,
                                  warmup=0)], run_quality(tmp_path), "ch1", "cls3")
    assert sorted((r["data"], r["runs"]) for r in rows) == [("/d/other/h5", 1), ("/d/study/h5", 2)]


def test_ross_bench_writes_the_table(tmp_path, capsys):
    from ross.cli import main

    torch.manual_seed(0)
    _results(tmp_path / "runs" / "s0", "lraspp", 0.61, "/d/study/h5", input_name="ch3")
    rc = main(["bench", "models=[lraspp,deeplabv3_compact]", "input=ch3", "size_px=32", "repeats=1", "warmup=0", "batch=2",
               f"runs={tmp_path / 'runs'}", f"out={tmp_path / 'zoo'}"])
    assert rc == 0
    table = (tmp_path / "zoo" / "zoo.md").read_text()
    assert "| lraspp | ch3 | cls3 |" in table and "| 61.00 |" in table and "| deeplabv3_compact |" in table
    assert "±" not in table.splitlines()[2]  # one run: no spread shown
    rows = list(csv.DictReader(open(tmp_path / "zoo" / "zoo.csv")))
    assert [r["model"] for r in rows] == ["lraspp", "deeplabv3_compact"] and rows[0]["runs"] == "1"
    assert main(["bench", "models=[nope]"]) == 2
    assert "no conf/model/nope.yaml" in capsys.readouterr().err


def test_ross_bench_skips_a_config_whose_extra_is_missing_unless_named(monkeypatch, capsys):
    import sys

    import ross.analysis.model_zoo as zoo
    from ross.cli import main

    monkeypatch.setitem(sys.modules, "segmentation_models_pytorch", None)  # as if the `smp` extra were absent
    monkeypatch.setattr(zoo, "model_configs", lambda: ["lraspp", "smp_unet_r18"])
    common = ["size_px=32", "repeats=1", "warmup=0", "batch=2", "runs=/nonexistent"]
    assert main(["bench", *common]) == 0
    out = capsys.readouterr()
    assert "smp_unet_r18 skipped" in out.err and "pip install -e '.[smp]'" in out.err
    assert "| lraspp |" in out.out and "| smp_unet_r18 |" not in out.out
    assert main(["bench", "models=[smp_unet_r18]", *common]) == 2
    assert "needs the `smp` extra" in capsys.readouterr().err


def test_runs_of_one_folder_group_across_checkouts_without_machine_paths(tmp_path):
    """The same data folder seen from two clones (paths.root_dir) is one group, named relative to
    the clone; a folder outside the clone keeps its absolute path."""
    for k, clone in enumerate(("/x/main", "/x/worktree")):
        cfg = _config(["model=deeplabv3_compact", "input=ch1", "classes=cls3", f"data.root={clone}/data/study/h5"])
        cfg["paths"] = {"root_dir": clone}
        (tmp_path / f"s{k}").mkdir()
        (tmp_path / f"s{k}" / "results.json").write_text(json.dumps({"config": cfg, "miou": 0.5 + k / 10}))
    _results(tmp_path / "o", "deeplabv3_compact", 0.3, "/elsewhere/h5")
    groups = {q.data: q.summary()["n"] for q in run_quality(tmp_path, ["deeplabv3_compact"])}
    assert groups == {"data/study/h5": 2, "/elsewhere/h5": 1}


def _seed_run(path, seed: int, ious: list[float], max_steps: int = 500) -> None:
    cfg = _config(["model=deeplabv3_compact", "input=ch3", "classes=cls3", "data.root=/d/study/h5"])
    cfg |= {"seed": seed, "trainer": {"max_steps": max_steps, "default_root_dir": str(path)}}
    path.mkdir(parents=True)
    doc = {"config": cfg, "miou": sum(ious) / 3, "iou": dict(zip(("ground", "bushes", "obstacles"), ious))}
    (path / "results.json").write_text(json.dumps(doc))


def test_seeds_of_one_recipe_are_averaged_and_other_recipes_kept_apart(tmp_path):
    """Per-class IoU is mean ± std over the seeds of one recipe; a run trained for longer is its own
    row, not a third seed; the run's own folder (trainer.default_root_dir) is not part of the recipe."""
    _seed_run(tmp_path / "s0", 0, [0.70, 0.20, 0.60])
    _seed_run(tmp_path / "s1", 1, [0.80, 0.30, 0.60])
    _seed_run(tmp_path / "long", 0, [0.90, 0.50, 0.70], max_steps=5000)
    groups = {q.recipe: q.summary() for q in run_quality(tmp_path, ["deeplabv3_compact"])}
    assert sorted(g["n"] for g in groups.values()) == [1, 2]
    two = next(g for g in groups.values() if g["n"] == 2)
    assert two["seeds"] == [0, 1]
    assert two["iou"]["bushes"] == pytest.approx((0.25, 0.0707), abs=1e-4)
    assert two["iou"]["obstacles"] == pytest.approx((0.60, 0.0))
    rows = zoo_rows([measure_cost(nn.Conv2d(3, 3, 1), "deeplabv3_compact", in_channels=3, size_px=4, repeats=1,
                                  warmup=0)], run_quality(tmp_path), "ch3", "cls3")
    table = markdown_table(rows).splitlines()
    assert "| IoU ground (%) | IoU bushes (%) | IoU obstacles (%) | mIoU (%) |" in table[0]
    row = next(line for line in table if "seeds 0, 1;" in line)
    assert "| 75.00 ± 7.07 | 25.00 ± 7.07 | 60.00 ± 0.00 | 53.33 ± 4.71 |" in row
    assert sum("| deeplabv3_compact |" in line for line in table) == 2


def test_baselines_under_the_runs_folder_become_rows_without_cost(tmp_path):
    """`ross baseline` results in the runs folder are rows of their class set's table, with no cost."""
    import yaml
    from h5_fixtures import write_sequence

    from ross.cli import main

    for k, name in enumerate(("a", "b", "c")):
        write_sequence(tmp_path / "data", name, n=2, size_px=32, seed=k)
    (tmp_path / "data" / "splits.yaml").write_text(yaml.safe_dump({"train": ["a", "b"], "val": ["c"], "test": []}))
    for classes in ("cls3", "cls2_1"):
        assert main(["baseline", "majority", "--data", str(tmp_path / "data"), "--classes", classes,
                     "--out", str(tmp_path / "runs" / f"majority_{classes}")]) == 0
    _seed_run(tmp_path / "runs" / "s0", 0, [0.70, 0.20, 0.60])
    rows = zoo_rows([], run_quality(tmp_path / "runs", ["deeplabv3_compact"]), "ch3", "cls3")
    assert [r["model"] for r in rows] == ["baseline: majority"]  # the cls2_1 one is not in a cls3 table
    doc = json.loads((tmp_path / "runs" / "majority_cls3" / "results.json").read_text())
    line = markdown_table(rows).splitlines()[2]
    assert line.startswith("| baseline: majority | – | cls3 | – | – | – | – | – | 1 (`")
    assert line.endswith(f"| {100 * doc['miou']:.2f} |") and ", label) |" in line
