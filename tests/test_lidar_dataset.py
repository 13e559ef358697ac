"""LIDAR segmentation data: layouts, class sets, file checks, augmentation, beam subsampling, batches."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from ross.config import CONF_DIR, compose
from ross.datasets.lidar import (
    BeamSpec,
    BeamSubsample,
    LidarDataModule,
    LidarSegDataset,
    PointAugment,
    SweepFile,
    beam_from_elevation,
    beam_index,
    class_set,
    collate_sweeps,
    get_layout,
    split_sweeps,
)
from ross.errors import RossConfigError, RossDataError
from ross.sensors.calib_yaml import Calib
from ross.sensors.lidar import write_bin, write_label
from ross.sensors.twin_folder import TwinFolder, TwinFolderWriter
from ross.taxonomy import IGNORE_INDEX, NAME_TO_ID, RELLIS_IDS
from ross.utils.instantiate import instantiate

RELLIS_NAMES, RELLIS_REMAP = class_set("rellis")
RELLIS_BIN, RELLIS_LABEL = "os1_cloud_node_kitti_bin", "os1_cloud_node_semantickitti_label_id"
REAL_CLASSES = {0, 3, 4, 17, 18, 19, 23, 31, 33}


def _scan(rng: np.random.Generator, n: int, ids: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random non-zero points and labels cycling through ``ids`` (instance bits set: & 0xFFFF)."""
    pts = rng.uniform(-20, 20, (n, 4)).astype(np.float32)
    pts[:, 3] = rng.uniform(0, 1, n)
    lab = np.resize(np.asarray(ids, np.uint32), n) | (np.uint32(7) << 16)
    return pts, lab


def _write(points_path: Path, label_path: Path, pts: np.ndarray, lab: np.ndarray) -> None:
    points_path.parent.mkdir(parents=True, exist_ok=True)
    label_path.parent.mkdir(parents=True, exist_ok=True)
    write_bin(points_path, pts)
    write_label(label_path, lab)


def _rellis_root(tmp_path: Path) -> tuple[Path, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """RELLIS-3D layout: 2 sequences x 2 scans of different sizes and classes, and pt_*.lst."""
    rng = np.random.default_rng(0)
    root, truth = tmp_path / "rellis", {}
    for k, (seq, stem, n, ids) in enumerate([("00000", "000000", 5, [3]), ("00000", "000001", 7, [4, 0]),
                                             ("00001", "000000", 6, [19, 33]), ("00001", "000001", 4, [23])]):
        rel = f"{seq}/{RELLIS_BIN}/{stem}.bin"
        truth[rel] = _scan(rng, n, ids)
        _write(root / rel, root / seq / RELLIS_LABEL / f"{stem}.label", *truth[rel])
    (root / "pt_train.lst").write_text(
        f"00001/{RELLIS_BIN}/000000.bin 00001/{RELLIS_LABEL}/000000.label\n\n"
        f"00000/{RELLIS_BIN}/000001.bin 00000/{RELLIS_LABEL}/000001.label\n")
    (root / "pt_val.lst").write_text(f"00000/{RELLIS_BIN}/000000.bin\n")  # label column left out
    return root, truth


# ----------------------------------------------------------------------------- layouts


def test_rellis3d_split_lists_pair_each_scan_with_its_labels(tmp_path):
    root, truth = _rellis_root(tmp_path)
    layout = get_layout("rellis3d")
    train = split_sweeps(layout, root, "pt_train.lst")
    assert [(s.points.relative_to(root).as_posix(), s.sequence) for s in train] == [
        (f"00001/{RELLIS_BIN}/000000.bin", "00001"), (f"00000/{RELLIS_BIN}/000001.bin", "00000")]
    ds = LidarSegDataset(train, remap=RELLIS_REMAP)
    for i, scan in enumerate(train):
        pts, lab = truth[scan.points.relative_to(root).as_posix()]
        s = ds[i]
        assert s["points"].dtype == torch.float32 and s["labels"].dtype == torch.int64
        assert np.array_equal(s["points"].numpy(), pts)
        assert np.array_equal(s["labels"].numpy(), RELLIS_REMAP[lab & 0xFFFF].astype(np.int64))
    assert 255 in ds[1]["labels"].tolist()  # scan 000001 of 00000 holds void
    # sequence names instead of a list file; the label column of a list file may be left out
    assert [s.points.name for s in split_sweeps(layout, root, ["00001"])] == ["000000.bin", "000001.bin"]
    (val,) = split_sweeps(layout, root, "pt_val.lst")
    assert val.labels == root / "00000" / RELLIS_LABEL / "000000.label"
    # no splits given: pt_train.lst / pt_val.lst, test falls back to val
    dm = LidarDataModule(layout="rellis3d", root=root, augment=None)
    assert len(dm.build_dataset("train")) == 2 and len(dm.build_dataset("test")) == 1


def test_semantickitti_layout(tmp_path):
    rng = np.random.default_rng(1)
    root = tmp_path / "kitti"
    for seq, n in (("00", 3), ("08", 5)):
        base = root / "sequences" / seq
        _write(base / "velodyne" / "000000.bin", base / "labels" / "000000.label", *_scan(rng, n, [10]))
    layout = get_layout("semantickitti")
    assert layout.sequence_names(root) == ["00", "08"]
    (scan,) = split_sweeps(layout, root, ["08"])
    assert scan.labels == root / "sequences/08/labels/000000.label" and scan.sequence == "08"
    assert len(LidarSegDataset([scan], remap=RELLIS_REMAP)[0]["points"]) == 5


def _twin_seq(root: Path, name: str, n_scans: int, train: int) -> None:
    w = TwinFolderWriter(root / name)
    w.write_calib(Calib(np.eye(4), lidar={"beams": 2, "columns": 3, "fov_deg": 10.0}))
    for k in range(n_scans):
        _write(root / name / "lidar" / f"{100 + k}.bin", root / name / "lidar_labels" / f"{100 + k}.label",
               *_scan(np.random.default_rng(k), 6, [3]))
    w.finish({"config": {"sequences": {"train": train}}})


def test_twin_layout_splits_from_meta_and_exact_beams(tmp_path):
    root = tmp_path / "raw"
    for name, n in (("seq_00", 2), ("seq_01", 1), ("seq_02", 3)):
        _twin_seq(root, name, n, train=2)
    (root / "seq_03" / "lidar").mkdir(parents=True)  # incomplete (no meta.yaml): not a sequence
    layout = get_layout("twin")
    assert layout.sequence_names(root) == ["seq_00", "seq_01", "seq_02"]
    assert layout.default_splits(root) == {"train": ["seq_00", "seq_01"], "val": ["seq_02"]}
    dm = LidarDataModule(layout="twin", root=root, augment=None)
    assert len(dm.build_dataset("train")) == 3 and len(dm.build_dataset("val")) == 3
    scan = dm.build_dataset("val").sweeps[0]
    assert scan.sensor == BeamSpec(beams=2, fov_deg=10.0, order="row_major")
    (root / "splits.yaml").write_text(yaml.safe_dump({"train": ["seq_02"], "val": ["seq_00"]}))
    assert layout.default_splits(root) == {"train": ["seq_02"], "val": ["seq_00"]}


# ----------------------------------------------------------------------------- bad inputs


def _bad_inputs(tmp_path: Path) -> dict[str, tuple[SweepFile, Path]]:
    rng = np.random.default_rng(2)
    out = {}
    for case in ("missing_label", "bad_size", "count", "unknown_id"):
        p, lab = tmp_path / case / "a.bin", tmp_path / case / "a.label"
        pts, ids = _scan(rng, 4, [2] if case == "unknown_id" else [3])  # 2 is no RELLIS-3D id
        _write(p, lab, pts, ids[:3] if case == "count" else ids)
        if case == "missing_label":
            lab.unlink()
        if case == "bad_size":
            p.write_bytes(p.read_bytes()[:-4])
        out[case] = (SweepFile(p, lab, case), p if case == "bad_size" else lab)
    return out


@pytest.mark.parametrize("case", ["missing_label", "bad_size", "count", "unknown_id"])
def test_bad_input_names_the_file(tmp_path, case):
    scan, culprit = _bad_inputs(tmp_path)[case]
    with pytest.raises(RossDataError, match=re.escape(str(culprit))):
        LidarSegDataset([scan], remap=RELLIS_REMAP)[0]


def test_bad_split_names_the_path(tmp_path):
    root, _ = _rellis_root(tmp_path)
    with pytest.raises(RossDataError, match=re.escape(str(root / "pt_nope.lst"))):
        split_sweeps(get_layout("rellis3d"), root, "pt_nope.lst")
    with pytest.raises(RossDataError, match="00009"):
        split_sweeps(get_layout("rellis3d"), root, ["00009"])
    with pytest.raises(RossConfigError, match="twin"):
        get_layout("kitti360")


# ----------------------------------------------------------------------------- class sets


def test_class_sets():
    assert len(RELLIS_NAMES) == len(RELLIS_IDS) - 1 == 19 and "void" not in RELLIS_NAMES
    assert RELLIS_REMAP[0] == IGNORE_INDEX
    mapped = RELLIS_REMAP[list(RELLIS_IDS[1:])]
    assert sorted(mapped.tolist()) == list(range(19))  # one training id per RELLIS class
    assert RELLIS_NAMES[RELLIS_REMAP[NAME_TO_ID["bush"]]] == "bush"
    names, cls3 = class_set("cls3")
    assert names == ["ground", "bushes", "obstacles"]
    assert [cls3[NAME_TO_ID[n]] for n in ("grass", "bush", "tree", "water", "void")] == [0, 1, 2, 255, 255]
    with pytest.raises(RossConfigError, match="cls3"):
        class_set("cls4")


# ----------------------------------------------------------------------------- real data


def test_real_rellis3d_scan(realdata):
    folder = realdata / "rellis3d"
    scan = SweepFile(folder / "000104.bin", folder / "000104.label", "00000")
    raw = np.fromfile(scan.labels, np.uint32) & 0xFFFF
    assert set(np.unique(raw).tolist()) == REAL_CLASSES
    full = LidarSegDataset([scan], remap=RELLIS_REMAP, drop_no_return=False)[0]
    assert full["points"].shape == (131072, 4) and full["labels"].shape == (131072,)
    lab = full["labels"].numpy()
    assert np.all(lab[raw == 0] == 255) and np.all(lab[raw != 0] != 255)
    present = {RELLIS_NAMES[t] for t in np.unique(lab[lab != 255])}
    assert present == {"grass", "tree", "person", "fence", "bush", "concrete", "puddle", "mud"}
    returns = LidarSegDataset([scan], remap=RELLIS_REMAP)[0]
    assert len(returns["points"]) == int(np.any(full["points"][:, :3].numpy() != 0, axis=1).sum()) < 131072


def test_rellis3d_config_beams_match_the_real_scan(realdata):
    """The organised OS1-64 scan is column-major (beam = k % 64); the configured elevation geometry
    recovers that beam for every return, where a symmetric ±16.6° fan would not."""
    sensor = yaml.safe_load((CONF_DIR / "lidar_data" / "rellis3d.yaml").read_text())["beams"]["sensor"]
    pts = np.fromfile(realdata / "rellis3d" / "000104.bin", np.float32).reshape(-1, 4)
    ret = np.any(pts[:, :3] != 0, axis=1)
    exact = beam_index(pts, BeamSpec(64, 33.4, order="column_major"))
    est = beam_index(pts, BeamSpec.from_config(sensor))
    assert np.mean(est[ret] == exact[ret]) > 0.999
    assert np.mean(beam_from_elevation(pts[ret, :3], BeamSpec(64, 33.2)) == exact[ret]) < 0.5


def test_mmdet3d_semantickitti_sample(realdata, tmp_path):
    """The layout fits once the sample sits in sequences/00/{velodyne,labels}; its SemanticKITTI
    ids are no RELLIS-3D ids (a clear error), and load with their own table."""
    src = realdata / "mmdet3d_semantickitti"
    seq = tmp_path / "sequences" / "00"
    for sub, name in (("velodyne", "000000.bin"), ("labels", "000000.label")):
        (seq / sub).mkdir(parents=True)
        (seq / sub / name).symlink_to(src / name)
    (scan,) = split_sweeps(get_layout("semantickitti"), tmp_path, ["00"])
    with pytest.raises(RossDataError, match=re.escape(str(scan.labels))):
        LidarSegDataset([scan], remap=RELLIS_REMAP)[0]
    table = np.full(260, 255, np.uint8)
    table[[50, 52, 70, 71, 80]] = [0, 0, 1, 1, 2]  # building, other-structure, vegetation, trunk, pole
    s = LidarSegDataset([scan], remap=table, known_ids=None, drop_no_return=False)[0]
    raw = np.fromfile(src / "000000.label", np.uint32) & 0xFFFF
    assert s["points"].shape == (50, 4) and np.array_equal(s["labels"].numpy(), table[raw])


# ----------------------------------------------------------------------------- augmentation


def test_rotation_by_the_drawn_angle():
    aug = PointAugment(rotate_deg=180, flip_x=0, flip_y=0, scale=(1, 1), jitter_std_m=0)
    pts, _ = _scan(np.random.default_rng(3), 200, [3])
    params = aug.sample(np.random.default_rng(4))
    out = aug.apply(pts, params, np.random.default_rng(0))
    turn = np.arctan2(out[:, 1], out[:, 0]) - np.arctan2(pts[:, 1], pts[:, 0])
    turn = np.angle(np.exp(1j * turn))
    assert abs(params.yaw_rad) > 0.1 and np.allclose(turn, params.yaw_rad, atol=1e-4)
    assert np.allclose(out[:, 2:], pts[:, 2:]) and out.shape == pts.shape
    yaws = [aug.sample(np.random.default_rng(s)).yaw_rad for s in range(200)]
    assert min(yaws) < -2.8 and max(yaws) > 2.8  # uniform in ±180°


def test_flips_scale_and_jitter():
    pts, _ = _scan(np.random.default_rng(5), 5000, [3])
    rng = np.random.default_rng(0)
    fx = PointAugment(rotate_deg=0, flip_x=1, flip_y=0, scale=(1, 1))(pts, rng)
    assert np.allclose(fx[:, 0], -pts[:, 0]) and np.allclose(fx[:, 1:], pts[:, 1:])
    fy = PointAugment(rotate_deg=0, flip_x=0, flip_y=1, scale=(1, 1))(pts, rng)
    assert np.allclose(fy[:, 1], -pts[:, 1]) and np.allclose(fy[:, [0, 2, 3]], pts[:, [0, 2, 3]])
    sc = PointAugment(rotate_deg=0, flip_x=0, flip_y=0, scale=(0.5, 0.6))
    p = sc.sample(np.random.default_rng(1))
    out = sc.apply(pts, p, rng)
    assert 0.5 <= p.scale <= 0.6 and np.allclose(out[:, :3], pts[:, :3] * p.scale, atol=1e-4)
    assert np.allclose(out[:, 3], pts[:, 3])
    jit = PointAugment(rotate_deg=0, flip_x=0, flip_y=0, scale=(1, 1), jitter_std_m=0.02, jitter_clip_m=0.03)
    d = jit(pts, rng)[:, :3] - pts[:, :3]
    assert 0.015 < d.std() < 0.02 and np.abs(d).max() <= 0.03 + 1e-5
    assert not np.allclose(d[:, 0], d[:, 1])  # per point and per axis, not one offset


def test_augmentation_in_training_only(tmp_path):
    root, truth = _rellis_root(tmp_path)
    aug = {"rotate_deg": 180, "flip_x": 0.5, "flip_y": 0.5, "scale": [0.9, 1.1], "jitter_std_m": 0.01}
    dm = LidarDataModule(layout="rellis3d", root=root, augment=aug, splits={"train": ["00001"], "val": ["00001"]})
    train, val = dm.build_dataset("train"), dm.build_dataset("val")
    torch.manual_seed(0)
    for i in range(len(val)):
        pts, lab = truth[val.sweeps[i].points.relative_to(root).as_posix()]
        v, t = val[i], train[i]
        assert np.array_equal(v["points"].numpy(), pts)  # identity at eval
        assert np.array_equal(t["labels"], v["labels"]) and t["points"].shape == v["points"].shape
        assert not np.allclose(t["points"][:, :3], v["points"][:, :3], atol=1e-2)
        assert np.array_equal(t["points"][:, 3], v["points"][:, 3])
    # the generator is seeded with torch.initial_seed() per process: same seed, same sample
    def draw(seed: int) -> np.ndarray:
        torch.manual_seed(seed)
        return dm.build_dataset("train")[0]["points"].numpy()
    assert np.array_equal(draw(1), draw(1)) and not np.allclose(draw(1), draw(2))


# ----------------------------------------------------------------------------- beams (twin)


@pytest.fixture(scope="module")
def twin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny twin: 2 sequences of a few OS1-128 sweeps (256 columns)."""
    from ross.sim import generate

    out = tmp_path_factory.mktemp("twin_lidar")
    generate(out, preset="quick", seed=0, overrides=[
        "sequences.radar_scans=[1,1]", "sequences.train=1", "world.margin_m=20", "lidar.columns=256",
        "progress=false", "workers=1"])
    return out


def test_beam_subsampling_halves_a_twin_sweep(twin):
    seq = TwinFolder(twin / "seq_00")
    sweep = seq.read_lidar(int(seq.lidar_stamps_us[0]))
    (scan,) = split_sweeps(get_layout("twin"), twin, ["seq_00"])[:1]
    assert scan.sensor == BeamSpec(beams=128, fov_deg=45.0, order="row_major")
    half = LidarSegDataset([scan], remap=RELLIS_REMAP, beams=BeamSubsample(every=2), drop_no_return=False)[0]
    even = sweep.ring % 2 == 0
    assert np.array_equal(half["points"].numpy(), sweep.points[even])  # whole beams 0, 2, ..., 126
    assert np.array_equal(half["labels"].numpy(), RELLIS_REMAP[sweep.labels[even]])
    # returns only: the distinct beams halve, and each kept beam keeps all its returns
    ret = sweep.returns()
    kept = LidarSegDataset([scan], remap=RELLIS_REMAP, beams=BeamSubsample(every=2))[0]["points"].numpy()
    beams_all = np.unique(sweep.ring[ret])
    assert len(kept) == int((ret & even).sum())
    spec45 = BeamSpec(beams=128, fov_deg=45.0)
    kept_beams = beam_from_elevation(kept[:, :3], spec45)
    assert len(beams_all) >= 100 and set(np.unique(kept_beams)) == set(beams_all[beams_all % 2 == 0])
    assert len(np.unique(kept_beams)) in (len(beams_all) // 2, (len(beams_all) + 1) // 2)
    # without the exact index the elevation recovers the twin's beams
    assert np.array_equal(beam_from_elevation(sweep.points[ret, :3], spec45), sweep.ring[ret])
    odd = BeamSubsample(every=2, offset=1).mask(sweep.points, scan.sensor)
    assert np.array_equal(odd, sweep.ring % 2 == 1)


def test_elevation_beams_need_a_sensor_and_organised_orders_check_the_count():
    pts = np.zeros((10, 4), np.float32)
    with pytest.raises(RossConfigError, match="beams.sensor"):
        BeamSubsample(every=2).mask(pts, None, "x.bin")
    with pytest.raises(RossDataError, match="x.bin"):
        beam_index(pts, BeamSpec(4, 10.0, order="row_major"), "x.bin")
    assert beam_index(pts[:8], BeamSpec(4, 10.0, order="row_major")).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    assert beam_index(pts[:8], BeamSpec(4, 10.0, order="column_major")).tolist() == [0, 1, 2, 3] * 2


# ----------------------------------------------------------------------------- batches


def test_collate_batch_index():
    def sample(n: int, v: float) -> dict:
        return {"points": torch.full((n, 4), v), "labels": torch.full((n,), int(v)), "sequence": "s", "index": n}
    b = collate_sweeps([sample(3, 1.0), sample(0, 5.0), sample(2, 2.0)])
    assert b["batch"].dtype == torch.int64 and b["batch"].tolist() == [0, 0, 0, 2, 2]
    assert b["counts"].tolist() == [3, 0, 2] and b["points"].shape == (5, 4)
    assert b["points"][:, 0].tolist() == [1, 1, 1, 2, 2] and b["labels"].tolist() == [1, 1, 1, 2, 2]


def test_max_points_cap_and_loader(twin):
    dm = LidarDataModule(layout="twin", root=twin, max_points=1000, batch_size=2, augment=None,
                         beams={"every": 2}, intensity_scale=1 / 255)
    val = dm.build_dataset("val")
    full = LidarSegDataset(val.sweeps, remap=RELLIS_REMAP, beams=val.beams, intensity_scale=1 / 255)
    a, b, ref = val[0], val[0], full[0]
    assert len(a["points"]) == 1000 and torch.equal(a["points"], b["points"])  # repeatable at eval
    rows = {tuple(p): l for p, l in zip(ref["points"].tolist(), ref["labels"].tolist())}
    assert all(rows[tuple(p)] == l for p, l in zip(a["points"].tolist(), a["labels"].tolist()))
    batch = next(iter(dm.train_dataloader()))
    assert batch["points"].shape == (2000, 4) and batch["labels"].shape == (2000,)
    assert batch["batch"].tolist() == [0] * 1000 + [1] * 1000
    assert float(batch["points"][:, 3].max()) <= 1.0  # intensity 0..255 scaled by 1/255


# ----------------------------------------------------------------------------- configs


@pytest.mark.parametrize("name,layout", [("twin_lidar", "twin"), ("rellis3d", "rellis3d")])
def test_lidar_data_configs_instantiate(tmp_path, name, layout):
    cfg = compose("train", [f"+lidar_data={name}", f"lidar_data.root={tmp_path}", "lidar_data.classes=cls3"])
    dm = instantiate(cfg.lidar_data)
    assert isinstance(dm, LidarDataModule) and dm.layout_name == layout and dm.num_classes == 3
    assert dm.augment is not None and (dm.beams is not None) == (layout == "twin")
    assert cfg.data._target_.endswith("RadarSegDataModule")  # the radar data config is untouched
