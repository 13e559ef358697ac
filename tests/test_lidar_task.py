"""LIDAR segmentation training and its use in label generation, on a tiny twin (32 beams x 128
columns, 2 sequences of 6 sweeps): the training config and experiments, results.json, the loss,
the checkpoint -> labeller round trip, ``lidar_labels=model`` in ``ross labels``, ``ross lidar-label``."""

from __future__ import annotations

import json
import math
import os
import shutil
import types
from pathlib import Path

import numpy as np
import pytest
import torch

from ross.analysis.metrics import segmentation_metrics
from ross.config import compose
from ross.datasets.lidar import class_set
from ross.errors import RossConfigError
from ross.models import cylinder3d
from ross.models.lidar_inference import CheckpointLabeller, load_point_labeller
from ross.sensors.lidar import read_bin, read_label
from ross.tasks.lidar_segmentation import LidarSegTask
from ross.tasks.radar_segmentation import weights_from_frequencies
from ross.taxonomy import IGNORE_INDEX, NAME_TO_ID
from train_fixtures import compose_run, run_script

torch.set_num_threads(1)  # CPU index_add / batch_norm stall with 2 threads on a shared VM

TINY_TRAIN = ["lidar_data.classes=cls3", "lidar_model.grid_size=[32,32,8]", "lidar_model.init_size=4",
              "trainer=cpu", "trainer.max_steps=3", "trainer.val_check_interval=3", "trainer.log_every_n_steps=1",
              "trainer.enable_progress_bar=false", "trainer.enable_model_summary=false"]


@pytest.fixture(scope="module")
def twin(tmp_path_factory) -> Path:
    """A tiny twin recording: seq_00 (train) and seq_01 (val), 6 sweeps of 32 x 128 points each."""
    from ross.sim import generate

    out = tmp_path_factory.mktemp("lidar_twin")
    generate(out, preset="quick", seed=1, overrides=["sequences.radar_scans=[2,2]", "sequences.train=1",
                                                     "world.margin_m=30", "progress=false", "lidar.columns=128",
                                                     "lidar.beams=32"])
    return out


def _train(twin: Path, out: Path, extra: list[str] = ()):
    from ross.train_lidar import train

    cfg = compose_run("train_lidar", out, [f"lidar_data.root={twin}", *TINY_TRAIN, *extra])
    return cfg, *train(cfg)


@pytest.fixture(scope="module")
def run(twin, tmp_path_factory):
    """One 3-step training run: (cfg, metrics, objects, run folder)."""
    out = tmp_path_factory.mktemp("lidar_run") / "run"
    return (*_train(twin, out), out)


def _label_counts(folder: Path) -> np.ndarray:
    ids = np.concatenate([read_label(p) for p in sorted(folder.glob("*.label"))])
    return np.bincount(ids, minlength=256)


def test_training_writes_results_json_from_the_whole_val_split(run, twin):
    cfg, metrics, objects, out = run
    doc = json.loads((out / "results.json").read_text())
    names = ["ground", "bushes", "obstacles"]
    assert doc["classes"] == names and set(doc["iou"]) == set(doc["acc"]) == set(names)
    assert doc["experiment"] == "lidar_cyl3d" and doc["split"] == "val"
    assert (out / "confusion.png").is_file() and Path(doc["checkpoint"]).parent.name == "checkpoints"
    # the matrix counts every labelled val point once (dataset level, void and unmapped ids left out):
    # a per-batch matrix, a void row, or the training split would give another total
    dm = objects["datamodule"]
    val = dm.build_dataset("val")
    labelled = sum(int((val[i]["labels"] != IGNORE_INDEX).sum()) for i in range(len(val)))
    cm = np.array(doc["confusion_matrix"])
    assert cm.shape == (3, 3) and cm.sum() == labelled > 0
    # logged and written metrics are the radar task's metric code on that matrix
    s = segmentation_metrics(cm)
    assert doc["miou"] == pytest.approx(metrics["val/mIoU"], abs=1e-6) == pytest.approx(s["miou"], abs=1e-6)
    assert metrics["val/mAcc"] == pytest.approx(s["macc"], abs=1e-6)
    assert {f"val/IoU_{n}" for n in names} <= set(metrics)
    assert objects["trainer"].global_step == 3


def test_checkpoint_carries_the_net_config_weights_and_rellis_ids(run, twin):
    _, _, objects, out = run
    hp = torch.load(objects["checkpoint"], map_location="cpu", weights_only=True)["hyper_parameters"]
    assert hp["net_config"]["num_classes"] == 3 and hp["net_config"]["_target_"] == "ross.models.cylinder3d"
    assert hp["intensity_scale"] == pytest.approx(1 / 255)
    # most frequent training member per class, from the training label files: ground is grass (3), not
    # dirt (1, the smallest member id a lazy mapping would pick)
    counts = _label_counts(twin / "seq_00" / "lidar_labels")
    names, remap = class_set("cls3")
    expected = [int(np.flatnonzero(remap == c)[np.argmax(counts[remap == c])]) for c in range(3)]
    assert hp["rellis_ids"] == expected and expected[0] == NAME_TO_ID["grass"]
    # sqrt class weights from the training split's point frequencies (here every beam: the test
    # tolerance covers the every-2nd-beam subsample the data module counts)
    freq = np.bincount(remap[counts.nonzero()[0]], weights=counts[counts.nonzero()[0]], minlength=256)[:3]
    w = weights_from_frequencies(freq / freq.sum(), "sqrt")
    assert hp["class_weights"] == pytest.approx(w, rel=0.15)


def _separable_cloud(rng: np.random.Generator, n: int = 300) -> tuple[torch.Tensor, torch.Tensor]:
    """Ground plane (class 0), a bush blob (1), a tall pole (2), void points (255) in between."""
    ground = np.c_[rng.uniform(-10, 10, (n, 2)), np.full(n, -1.5)]
    bush = rng.normal([5, 5, -1.0], 0.3, (n // 3, 3))
    pole = np.c_[rng.normal([-5, 5], 0.1, (n // 3, 2)), rng.uniform(-1.5, 1.5, n // 3)]
    void = rng.uniform(-10, 10, (n // 6, 3))
    xyz = np.concatenate([ground, bush, pole, void])
    labels = np.repeat([0, 1, 2, IGNORE_INDEX], [n, n // 3, n // 3, n // 6])
    pts = np.c_[xyz, rng.uniform(0, 1, len(xyz))].astype(np.float32)
    return torch.from_numpy(pts), torch.from_numpy(labels)


def test_the_task_loss_falls_and_is_weighted_ce_plus_lovasz():
    torch.manual_seed(0)
    pts, labels = _separable_cloud(np.random.default_rng(0))
    batch = {"points": pts, "batch": torch.zeros(len(pts), dtype=torch.long), "labels": labels,
             "counts": torch.tensor([len(pts)])}
    net = cylinder3d(num_classes=3, grid_size=(16, 16, 8), rho_range=(0.0, 16.0), z_range=(-2.0, 2.0), init_size=4)
    task = LidarSegTask(net, class_names=["ground", "bushes", "obstacles"], class_weights=[0.5, 1.0, 2.0])
    opt = torch.optim.Adam(task.parameters(), lr=2e-2)
    losses = []
    for _ in range(12):
        out, target, n = task._run_net(batch)
        loss, _ = task._loss(out, target)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert n == 1 and losses[-1] < 0.3 * losses[0], losses  # measured 2.08 -> 0.13
    # the loss is the weighted CE over non-void points plus the Lovász term: a task that drops the
    # Lovász term, the weights, or lets void points in gives another number
    from ross.models.losses import lovasz_softmax

    with torch.no_grad():
        logits = task.net(pts, batch["batch"])
        keep = labels != IGNORE_INDEX
        ce = torch.nn.functional.cross_entropy(logits[keep], labels[keep], weight=torch.tensor([0.5, 1.0, 2.0]))
        expected = ce + lovasz_softmax(logits.softmax(1), labels)
        assert float(task._loss(logits, labels)[0]) == pytest.approx(float(expected), rel=1e-5)
        logits2 = logits.clone()  # void points' logits do not matter
        logits2[~keep] = torch.randn(int((~keep).sum()), 3) * 10
        assert float(task._loss(logits2, labels)[0]) == pytest.approx(float(expected), rel=1e-5)


class _IntensityNet(torch.nn.Module):
    """Class 1 where the (scaled) intensity exceeds 0.5, else class 0; records its batch sizes."""

    in_features = 4

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[int] = []

    def forward(self, points: torch.Tensor, batch: torch.Tensor) -> torch.Tensor:
        self.calls.append(int(batch.max()) + 1)
        hi = (points[:, 3] > 0.5).float()
        return torch.stack([1 - hi, hi], dim=1)


def test_labeller_scales_intensity_maps_ids_voids_no_returns_and_batches():
    net = _IntensityNet()
    lab = CheckpointLabeller(net, [3, 4], intensity_scale=1 / 255, batch_size=2)
    sweeps = []
    for k in range(3):
        pts = np.ones((5 + k, 4), np.float32)
        pts[:, 3] = [200.0, 20.0, 255.0, 0.0, 100.0] + [250.0] * k  # raw 0..255: scaled > 0.5 from 128 on
        pts[1, :3] = 0.0  # a no-return row -> void
        sweeps.append(pts)
    out = lab.label_sweeps(sweeps)
    assert net.calls == [2, 1]  # two sweeps per pass, then the rest
    assert [o.shape for o in out] == [(5,), (6,), (7,)] and all(o.dtype == np.uint16 for o in out)
    np.testing.assert_array_equal(out[0], [4, 0, 4, 3, 3])  # without the scale 20 and 100 would be 4
    np.testing.assert_array_equal(out[2][5:], [4, 4])
    np.testing.assert_array_equal(lab(sweeps[1]), out[1])


def test_checkpoint_labeller_round_trip(run, twin):
    _, _, objects, _ = run
    ckpt = objects["checkpoint"]
    hp = torch.load(ckpt, map_location="cpu", weights_only=True)["hyper_parameters"]
    lab = load_point_labeller(ckpt, batch_size=4, beyond_grid="clip")
    sweeps = [read_bin(p) for p in sorted((twin / "seq_01" / "lidar").glob("*.bin"))]
    far = np.array([[500.0, 0.0, 40.0, 10.0]], np.float32)  # far beyond the grid: clipped onto it
    out = lab.label_sweeps(sweeps + [far])
    assert int(load_point_labeller(ckpt)(far)[0]) == 0  # ... or void, the default
    for pts, ids in zip(sweeps, out):
        returns = np.any(pts[:, :3] != 0, axis=1)
        assert ids.shape == (len(pts),) and ids.dtype == np.uint16
        assert (ids[~returns] == 0).all() and set(np.unique(ids[returns])) <= set(hp["rellis_ids"])
    assert int(out[-1][0]) in hp["rellis_ids"]
    # the same as the trained net by hand (the task's weights, the training's intensity scale)
    net = objects["task"].net.eval()
    returns = np.any(sweeps[0][:, :3] != 0, axis=1)
    x = sweeps[0][returns].copy()
    x[:, 3] /= 255
    with torch.no_grad():
        pred = net(torch.from_numpy(x), torch.zeros(len(x), dtype=torch.long)).argmax(1).numpy()
    np.testing.assert_array_equal(out[0][returns], np.asarray(hp["rellis_ids"])[pred])


def test_labeller_errors_name_the_file(tmp_path):
    with pytest.raises(RossConfigError, match="nope.ckpt not found"):
        load_point_labeller(tmp_path / "nope.ckpt")
    radar_like = tmp_path / "radar.ckpt"
    torch.save({"hyper_parameters": {"class_names": ["a"]}, "state_dict": {}}, radar_like)
    with pytest.raises(RossConfigError, match="radar.ckpt: no net_config, rellis_ids"):
        load_point_labeller(radar_like)
    with pytest.raises(RossConfigError, match="needs a checkpoint"):
        load_point_labeller(None)


@pytest.fixture()
def unlabelled(twin, tmp_path) -> Path:
    """A copy of the twin without its .label files: lidar_labels=file cannot run on it."""
    raw = tmp_path / "raw"
    shutil.copytree(twin, raw)
    for d in raw.glob("*/lidar_labels"):
        shutil.rmtree(d)
    return raw


def test_lidar_labels_model_with_the_checkpoint_runs_label_generation(run, unlabelled, tmp_path, capsys):
    from ross.cli import main
    from ross.datasets.labelgen.config import compose_labels

    ckpt = run[2]["checkpoint"]
    args = [f"raw_dir={unlabelled}", f"out_dir={tmp_path / 'h5'}", "workers=1", "progress=false",
            "report.enabled=false"]
    # the file labels are gone: only a labeller that really runs the checkpoint can build the files
    assert main(["labels", *args, "lidar_labels=file"]) == 2
    assert "has no labels" in capsys.readouterr().err
    assert main(["labels", *args, "lidar_labels=model", f"lidar_labels.ckpt={ckpt}"]) == 0
    assert sorted(p.name for p in (tmp_path / "h5").glob("*.h5")) == ["seq_00.h5", "seq_01.h5"]
    assert "built 2" in capsys.readouterr().out
    # a retrained checkpoint at the same path makes the files stale (its size and time are hashed)
    assert main(["labels", *args, "lidar_labels=model", f"lidar_labels.ckpt={ckpt}"]) == 0
    assert "fresh 2" in capsys.readouterr().out
    st = os.stat(ckpt)
    os.utime(ckpt, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert main(["labels", *args, "lidar_labels=model", f"lidar_labels.ckpt={ckpt}"]) == 0
    assert "built 2" in capsys.readouterr().out
    # the height rule stays a named baseline; the model without a checkpoint is one clear error
    height = compose_labels(["lidar_labels=height", *args])["lidar_labels"]
    assert height["kind"] == "model" and height["model"]["_target_"].endswith("build_height_labeller")
    assert compose_labels(args)["lidar_labels"]["kind"] == "file"
    assert main(["labels", *args, "lidar_labels=model", "overwrite=true"]) == 2
    assert "needs a checkpoint" in capsys.readouterr().err


def test_ross_lidar_label_writes_one_label_per_sweep(run, unlabelled, capsys):
    from ross.cli import main

    ckpt = run[2]["checkpoint"]
    rc = main(["lidar-label", f"raw_dir={unlabelled}", f"ckpt={ckpt}", "out_subdir=pred", "batch_size=4",
               "progress=false"])
    assert rc == 0 and "wrote 12 .label files" in capsys.readouterr().out
    lab = load_point_labeller(ckpt)
    for seq in ("seq_00", "seq_01"):
        bins = sorted((unlabelled / seq / "lidar").glob("*.bin"))
        labels = sorted((unlabelled / seq / "pred").iterdir())
        assert [p.stem for p in labels] == [b.stem for b in bins] and len(bins) == 6  # no temporary files left
        for b, p in zip(bins, labels):
            pts = read_bin(b)
            assert p.stat().st_size == 4 * len(pts)  # uint32, one per point of its .bin
        np.testing.assert_array_equal(read_label(labels[0]), lab(read_bin(bins[0])))
    # a bad checkpoint or raw_dir: one line, exit 2
    for bad in ([f"raw_dir={unlabelled}", f"ckpt={unlabelled / 'nope.ckpt'}"], ["raw_dir=/nonexistent", f"ckpt={ckpt}"],
                [f"raw_dir={unlabelled}"]):
        assert main(["lidar-label", *bad, "progress=false"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("ross lidar-label: error:"), err
    assert main(["lidar-label", f"raw_dir={unlabelled}", f"ckpt={unlabelled / 'nope.ckpt'}"]) == 2
    assert "nope.ckpt not found" in capsys.readouterr().err


@pytest.mark.parametrize("experiment,val_every", [("twin_cpu", 2), ("twin_64to128", 1)])
def test_experiments_compose_and_run_two_steps(twin, tmp_path, experiment, val_every):
    cfg, metrics, objects = _train(twin, tmp_path / "run", [f"experiment_lidar={experiment}", "trainer.max_steps=2",
                                                            "trainer.val_check_interval=2"])
    assert cfg.name == f"lidar_{experiment}" and cfg.lidar_data.classes == "cls3"
    dm = objects["datamodule"]
    assert dm.datasets["train"].beams.every == 2
    val = dm.datasets["val"]
    assert (val.beams.every if val.beams else 1) == val_every
    # 64to128 validates the full sweeps: every return of the val .bin files is a val point
    returns = sum(int(np.any(read_bin(s.points)[:, :3] != 0, axis=1).sum()) for s in val.sweeps)
    assert (sum(len(val[i]["points"]) for i in range(len(val))) == returns) == (val_every == 1)
    assert objects["trainer"].global_step == 2 and "val/mIoU" in metrics


def test_train_lidar_script_reports_a_user_error_in_one_line(tmp_path):
    res = run_script("train_lidar.py", [f"lidar_data.root={tmp_path / 'missing'}", f"paths.log_dir={tmp_path}",
                                        "trainer=cpu", "trainer.enable_progress_bar=false"])
    assert res.returncode == 2, res.stderr[-2000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("train_lidar.py: error:")]
    assert len(lines) == 1 and "missing: folder not found" in lines[0] and "Traceback" not in res.stderr


def test_config_composes_without_radar_groups():
    cfg = compose("train_lidar", [])
    assert "data" not in cfg and "model" not in cfg and "classes" not in cfg
    assert cfg.task._target_.endswith("LidarSegTask") and cfg.lidar_model._target_ == "ross.models.cylinder3d"
    with pytest.raises(RossConfigError, match="lidar_model.num_classes=5"):
        from ross.train_lidar import net_config

        net_config(compose("train_lidar", ["lidar_model.num_classes=5"]), 3)


class _GridNet(_IntensityNet):
    """_IntensityNet with a Cylinder3D-like grid whose radial range ends at 10 m."""

    def __init__(self) -> None:
        super().__init__()
        self.grid = types.SimpleNamespace(hi=torch.tensor([10.0, math.pi, 2.0]))


def test_labeller_voids_points_beyond_the_grid_unless_told_to_clip():
    pts = np.array([[3.0, 4.0, 0.0, 255.0], [6.0, 8.0, 0.0, 255.0], [8.0, 8.0, 0.0, 255.0]], np.float32)
    np.testing.assert_array_equal(CheckpointLabeller(_GridNet(), [3, 4], intensity_scale=1 / 255)(pts), [4, 4, 0])
    np.testing.assert_array_equal(CheckpointLabeller(_GridNet(), [3, 4], intensity_scale=1 / 255,
                                                     beyond_grid="clip")(pts), [4, 4, 4])
    with pytest.raises(RossConfigError, match="beyond_grid='far'"):
        CheckpointLabeller(_GridNet(), [3, 4], beyond_grid="far")


def test_a_twin_checkpoint_labels_the_real_rellis3d_scan(run, realdata):
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from bench_lidar_real_scan import score_scan

    scan = realdata / "rellis3d" / "000104.bin"
    if not scan.is_file():
        pytest.skip(f"{scan} absent")
    out = score_scan(run[2]["checkpoint"], scan)
    points, ids = read_bin(scan), read_label(scan.with_suffix(".label"))
    labelled = np.any(points[:, :3] != 0, axis=1) & (class_set("cls3")[1][ids] != 255)
    assert out["points"] == 131072 and out["scored"] == int(labelled.sum())  # every return with a cls3 label
    m = out["metrics"]
    assert set(m["iou"]) == {"ground", "bushes", "obstacles"} and np.isfinite(m["miou"])
    assert 0.5 < out["truth_shares"]["ground"] < 0.75  # RELLIS ids were read and merged (63 % ground)
