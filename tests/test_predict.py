"""`ross predict`: a 2-step ch3 checkpoint on HDF5 files, a Navtech PNG folder and a ROS 2 bag.

The HDF5 case is checked against the training itself: its data module's own validation samples
(normalised with the statistics it computes from the training split, frames in its order) through
the trained network give the class maps and confidences ``ross predict`` wrote.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from h5_fixtures import write_sequence
from PIL import Image
from test_sensors_io import make_tiny_sequence
from train_fixtures import compose_run, make_data, tiny_overrides

from ross.cli import main as ross_main
from ross.sensors.bag_writer import write_sequence_bag
from ross.train import train
from ross.utils.instantiate import instantiate

#: the factor on the head's last weights: a 2-step network is nearly uniform (confidence ~1/3 everywhere,
#: one class); scaled, its classes and confidences follow its input, so a wrong input shows
SHARPEN = 50.0


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):
    """``(cfg, net, checkpoint)`` of a 2-step ch3cls3 run on three 64 px sequences of 6 scans, its head's last
    weights (not the bias) times :data:`SHARPEN` in the network and in the checkpoint alike."""
    root = make_data(tmp_path_factory.mktemp("h5"))
    cfg = compose_run("train", tmp_path_factory.mktemp("run"), tiny_overrides(root) + ["experiment=ch3cls3",
                                                                                       "logger=none"])
    _, objects = train(cfg)
    last = Path(cfg.paths.output_dir) / "checkpoints" / "last.ckpt"
    ckpt = torch.load(last, map_location="cpu", weights_only=True)
    key = [k for k in ckpt["state_dict"] if k.endswith(".weight")][-1]  # the head's final 1x1 conv
    ckpt["state_dict"][key] = ckpt["state_dict"][key] * SHARPEN
    net = copy.deepcopy(objects["task"].net).eval()
    net.get_parameter(key[len("net."):]).data.mul_(SHARPEN)
    torch.save(ckpt, last.with_name("sharp.ckpt"))
    return cfg, net, last.with_name("sharp.ckpt")


def _predict(ckpt: Path, inp: Path, out: Path, *extra: str) -> None:
    assert ross_main(["predict", f"ckpt={ckpt}", f"input={inp}", f"out={out}", "progress=false", *extra]) == 0


def _reference(cfg, net, channels: list[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The training's own validation samples (seq02: its data module, which computes its statistics from the
    training split) through the trained network: classes and confidence."""
    ds = instantiate(cfg.data).build_dataset("val")
    images = torch.stack([ds[i]["image"] for i in range(len(ds))])
    if channels is not None:
        images = images[:, channels]
    with torch.no_grad():
        confidence, classes = net(images).softmax(1).max(1)
    return classes.numpy().astype(np.uint8), confidence.numpy()


def test_the_checkpoint_records_how_its_input_was_made(trained) -> None:
    cfg, _, ckpt = trained
    dm = instantiate(cfg.data)
    record = torch.load(ckpt, map_location="cpu", weights_only=True)["hyper_parameters"]["inference"]
    stats = dm.standardization_stats()
    assert record["normalization"] == {"kind": "standardize", "base": "linear", **stats}
    assert (record["frames"], record["first_frames"], record["size_px"], record["resolution_m"]) == (3, "replicate",
                                                                                                      64, 0.5)
    assert record["class_groups"] == {k: list(v) for k, v in cfg.classes.groups.items()}


def test_predict_on_hdf5_equals_the_trained_network_on_the_training_samples(trained, tmp_path: Path, capsys) -> None:
    cfg, net, ckpt = trained
    _predict(ckpt, Path(cfg.data.root), tmp_path / "out")
    summary = capsys.readouterr().out
    assert "3 sequences" in summary and "18 scans" in summary and "obstacles" in summary
    got = np.load(tmp_path / "out" / "seq02" / "classes.npz")
    classes, confidence = _reference(cfg, net)
    assert len(np.unique(classes)) > 1  # a map that shows its input
    np.testing.assert_array_equal(got["classes"], classes)
    np.testing.assert_allclose(got["confidence"].astype(np.float32), confidence, atol=1e-3)
    # the comparison can fail: the same samples with their frames reversed give other maps
    reversed_classes, _ = _reference(cfg, net, channels=[2, 1, 0])
    assert (got["classes"] != reversed_classes).mean() > 0.01
    assert list(got["class_names"]) == ["ground", "bushes", "obstacles"] and got["colours"].shape == (3, 3)
    assert got["scan"].tolist() == list(range(6)) and np.all(np.diff(got["timestamp_us"]) > 0)


def test_outputs_per_sequence_overlays_gif_and_a_rerun_replaces_them(trained, tmp_path: Path) -> None:
    cfg, _, ckpt = trained
    out = tmp_path / "out"
    for _ in range(2):  # a second run over the same out replaces each sequence folder whole
        _predict(ckpt, Path(cfg.data.root) / "seq00.h5", out, "gif_max_frames=4")
    assert sorted(p.name for p in out.iterdir()) == ["seq00"]
    folder = out / "seq00"
    stamps = np.load(folder / "classes.npz")["timestamp_us"]
    assert sorted(p.name for p in (folder / "overlay").iterdir()) == [f"{t}.png" for t in stamps]
    picture = np.asarray(Image.open(folder / "overlay" / f"{stamps[0]}.png"))
    assert picture.shape[1] == 256 and picture.shape[0] > 256  # 64 px enlarged 4x, the legend below
    with Image.open(folder / "seq00.gif") as gif:
        assert gif.n_frames == 3  # 6 scans, at most 4 frames: every 2nd
    doc = json.loads((folder / "predict.json").read_text())
    assert doc["scans"] == 6 and doc["poses"] == "file" and doc["kind"] == "h5"
    assert sum(doc["shares"].values()) == pytest.approx(1.0)


def test_an_hdf5_file_on_another_grid_is_predicted_with_a_notice(trained, tmp_path: Path, capsys) -> None:
    _, _, ckpt = trained
    _predict(ckpt, write_sequence(tmp_path / "fine.h5", n=3, size_px=48, resolution_m=0.25), tmp_path / "out")
    assert "on the file's grid, 48 px at 0.25 m; the model was trained on 64 px at 0.5 m" in capsys.readouterr().out
    assert np.load(tmp_path / "out" / "fine" / "classes.npz")["classes"].shape == (3, 48, 48)


def test_png_folders_and_a_bag_of_the_same_scans_give_the_same_maps(trained, tmp_path: Path, capsys) -> None:
    _, _, ckpt = trained
    seq = make_tiny_sequence(tmp_path / "raw" / "seqA", n_radar=4)
    make_tiny_sequence(tmp_path / "raw" / "seqB", n_radar=3, seed=1)
    bag = write_sequence_bag(seq, tmp_path / "bags" / "seqA")
    _predict(ckpt, tmp_path / "raw", tmp_path / "from_png")  # a folder of sequence folders with radar/
    png_summary = capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "from_png").iterdir()) == ["seqA", "seqB"]
    _predict(ckpt, bag, tmp_path / "from_bag")
    bag_summary = capsys.readouterr().out
    a, b = np.load(tmp_path / "from_png" / "seqA" / "classes.npz"), np.load(tmp_path / "from_bag" / "seqA" / "classes.npz")
    assert a["classes"].shape == (4, 64, 64)  # the checkpoint's grid
    np.testing.assert_array_equal(a["classes"], b["classes"])
    np.testing.assert_array_equal(a["confidence"], b["confidence"])
    np.testing.assert_array_equal(a["timestamp_us"], b["timestamp_us"])
    for summary in (png_summary, bag_summary):
        assert "identity poses" in summary and "4 scans" in summary
    assert json.loads((tmp_path / "from_bag" / "seqA" / "predict.json").read_text())["kind"] == "bag"


def test_real_navtech_scans_oxford_and_boreas(trained, realdata: Path, tmp_path: Path, capsys) -> None:
    _, _, ckpt = trained
    _predict(ckpt, realdata / "oxford_radar_robotcar", tmp_path / "ox")
    assert "layout oxford" in capsys.readouterr().out
    got = np.load(tmp_path / "ox" / "oxford_radar_robotcar" / "classes.npz")
    assert got["classes"].shape == (5, 64, 64) and np.all(np.diff(got["timestamp_us"]) > 0)
    _predict(ckpt, realdata / "srd_boreas_doppler", tmp_path / "bo", "grid.size_px=96", "grid.resolution_m=0.25")
    assert "layout boreas" in capsys.readouterr().out
    assert np.load(tmp_path / "bo" / "srd_boreas_doppler" / "classes.npz")["classes"].shape == (1, 96, 96)
