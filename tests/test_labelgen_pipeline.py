"""Label generation end to end on tiny synthetic sequences: HDF5 output per DESIGN §4, fidelity,
fresh/stale files, a killed run resuming, a bag giving the folder's labels, `ross labels`, the
data config, and one clear error (nothing half-written) for each kind of bad input."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from ross.datasets.h5format import validate_sequence_file
from ross.datasets.labelgen import ensure_dataset
from ross.datasets.labelgen import pipeline as P
from ross.datasets.labelgen.config import compose_labels
from ross.datasets.labelgen.runner import generate_labels
from ross.datasets.labelgen.fidelity import gate_failures, sequence_fidelity, write_report
from ross.datasets.labelgen.write import config_hash
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.datasets.sources.twin import TwinRecording
from ross.errors import RossConfigError, RossDataError
from ross.sensors.bag_writer import write_sequence_bag  # rosbags is a hard dependency: imported, never skipped
from ross.fileio import write_yaml
from labelgen_fixtures import labels_config as _cfg


@pytest.fixture(scope="module")
def raw(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("raw")
    write_synthetic_sequence(root / "seq_a", radar_scans=5, seed=0)
    write_synthetic_sequence(root / "seq_b", radar_scans=4, seed=1, speed_mps=3.0)
    write_yaml(root / "splits.yaml", {"train": ["seq_a"], "val": ["seq_b"]})
    return root


# Label-fidelity gates on the synthetic recording (cls3, valid pixels): per-class IoU and mIoU.
# Measured with the default pipeline: ground 0.995, bushes 0.837, obstacles 0.362, mIoU 0.731
# (its small boxes have faces on pixel boundaries and unseen tops: obstacles stay low here).
GATES = {"min_iou": {"ground": 0.98, "bushes": 0.75, "obstacles": 0.30}, "min_miou": 0.68}
# accumulate.window_s=0.5 without motion compensation: 0.994 / 0.822 / 0.261, mIoU 0.692
WINDOW_GATES = {"min_iou": {"ground": 0.98, "bushes": 0.75, "obstacles": 0.20}, "min_miou": 0.63}


@pytest.fixture(scope="module")
def labelled(raw, tmp_path_factory) -> tuple[Path, dict]:
    """The default pipeline's output folder for ``raw`` and its summary (built once)."""
    return generate_labels(_cfg(raw, tmp_path_factory.mktemp("labelled") / "h5"))


def _listing(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name != ".labels.lock") if out.exists() else []


def test_end_to_end_files_follow_design_and_match_truth(raw, labelled):
    out, summary = labelled
    assert summary["built"] == ["seq_a", "seq_b"]
    assert yaml.safe_load((out / "splits.yaml").read_text()) == {"train": ["seq_a"], "val": ["seq_b"]}
    for name, n in (("seq_a", 5), ("seq_b", 4)):
        info = validate_sequence_file(out / f"{name}.h5")
        assert info.num_scans == n and info.size_px == 64 and info.resolution_m == 0.5 and info.has_truth
        with h5py.File(out / f"{name}.h5") as f:
            assert f["radar"].chunks == (1, 64, 64)
            assert f["radar"][:].max() > 0
            assert np.all(np.diff(f["timestamp"][:]) > 0)
            valid, label = f["valid"][:], f["label"][:]
            assert valid.mean() > 0.5 and np.all(label[~valid] == 0) and np.all(label[valid] != 0)
            # /pose = T_world_radar at the scan's reference time (truth poses_radar; nominal = true calib here)
            rec = TwinRecording(raw / name)
            t, T = rec.truth_poses("radar")
            from ross.geometry import interpolate_poses

            np.testing.assert_allclose(f["pose"][:], interpolate_poses(t, T, f["timestamp"][:]), atol=1e-6)
            assert json.loads(f.attrs["config"])["hash"]
    report = json.loads((out / "labels_report.json").read_text())
    overall = report["overall_cls3"]
    assert list(overall)[:3] == ["iou", "miou", "agreement"]  # the headline first, agreement beside
    assert gate_failures(overall, **GATES) == []
    assert (out / "labels_overlay.png").is_file()
    for name in ("seq_a", "seq_b"):  # the workers' counts are the files' scores
        assert summary["sequences"][name]["fidelity_cls3"] == sequence_fidelity(out / f"{name}.h5")
        assert report["sequences"][name]["fidelity_cls3"] == sequence_fidelity(out / f"{name}.h5")


def test_a_labeller_writing_ground_everywhere_fails_the_gates_that_agreement_passed(labelled, tmp_path):
    # Keep permanently: it proves the fidelity gate means something. Ground dominates the pixels,
    # so grass on every valid pixel passes the old agreement gate (>= 0.97) while its bushes and
    # obstacles IoU are 0. Catches a gate back on agreement, or an mIoU/IoU that counts the
    # ignored column or averages with ground's weight.
    out, _ = labelled
    names = ["seq_a", "seq_b"]
    for name in names:
        dst = tmp_path / f"{name}.h5"
        dst.write_bytes((out / f"{name}.h5").read_bytes())
        with h5py.File(dst, "r+") as f:
            f["label"][...] = np.where(f["valid"][...], 3, 0).astype(np.uint8)  # 3 = grass
    overall = write_report(tmp_path, names, {}, {})["overall_cls3"]
    assert overall["agreement"] >= 0.97  # measured 0.992: the old gate would pass it
    assert overall["iou"]["bushes"] == 0.0 and overall["iou"]["obstacles"] == 0.0
    assert overall["shares"]["generated"] == {"ground": 1.0, "bushes": 0.0, "obstacles": 0.0}
    truth = overall["shares"]["truth"]
    assert sum(truth.values()) == pytest.approx(1.0) and truth["ground"] == pytest.approx(overall["agreement"])
    failures = gate_failures(overall, **GATES)
    assert len(failures) == 3 and all(any(w in f for f in failures) for w in ("bushes", "obstacles", "mIoU"))


def test_fresh_files_are_skipped_and_stale_ones_rebuilt(raw, tmp_path):
    out = tmp_path / "h5"
    generate_labels(_cfg(raw, out))
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    _, summary = generate_labels(_cfg(raw, out))
    assert summary["built"] == [] and summary["skipped_fresh"] == ["seq_a", "seq_b"]
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")} == mtimes
    _, summary = generate_labels(_cfg(raw, out, projection="majority"))  # another config: stale
    assert summary["built"] == ["seq_a", "seq_b"]
    _, summary = generate_labels(_cfg(raw, out, projection="majority", workers=4))  # not hashed
    assert summary["built"] == []


def test_inputs_outside_the_config_also_decide_freshness(raw, tmp_path):
    from ross.sensors.poses import write_stamped_poses

    t, T = TwinRecording(raw / "seq_a").truth_poses("lidar")
    poses = tmp_path / "seq_a.txt"
    write_stamped_poses(poses, t, T)
    odo = {"kind": "poses_file", "format": "stamped", "path": str(tmp_path / "{sequence}.txt")}
    out = tmp_path / "h5"
    generate_labels(_cfg(raw, out, sequences=["seq_a"], odometry=odo))
    _, summary = generate_labels(_cfg(raw, out, sequences=["seq_a"], odometry=odo,
                                      splits={"train": ["seq_a"]}))  # splits only write splits.yaml
    assert summary["skipped_fresh"] == ["seq_a"]
    T2 = T.copy()
    T2[:, 0, 3] += 0.5  # another trajectory in the same file name
    write_stamped_poses(poses, t, T2)
    _, summary = generate_labels(_cfg(raw, out, sequences=["seq_a"], odometry=odo))
    assert summary["built"] == ["seq_a"]


def test_a_killed_run_leaves_nothing_half_written_and_resumes(raw, tmp_path, monkeypatch):
    out = tmp_path / "h5"
    calls = {"n": 0}
    real = P.project_labels

    def dying(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 7:  # during the second sequence
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(P, "project_labels", dying)
    with pytest.raises(KeyboardInterrupt):
        generate_labels(_cfg(raw, out))
    assert _listing(out) == ["seq_a.h5"]  # seq_b's temporary file is gone, no splits yet
    validate_sequence_file(out / "seq_a.h5")
    # a leftover temporary file of a hard kill (SIGKILL) is cleaned up too
    (out / ".seq_b.h5.99999.tmp").write_bytes(b"partial")
    monkeypatch.setattr(P, "project_labels", real)
    _, summary = generate_labels(_cfg(raw, out))
    assert summary["skipped_fresh"] == ["seq_a"] and summary["built"] == ["seq_b"]
    assert _listing(out) == ["labels_overlay.png", "labels_report.json", "seq_a.h5", "seq_b.h5", "splits.yaml"]


def test_a_bag_of_a_sequence_gives_the_folders_labels(raw, tmp_path):
    bags = tmp_path / "bags"
    write_sequence_bag(raw / "seq_a", bags / "seq_a")
    folder_out, _ = generate_labels(_cfg(raw, tmp_path / "from_folder", sequences=["seq_a"]))
    # the bag has no truth: give the grid and the folder's trajectory (KITTI + times)
    rec = TwinRecording(raw / "seq_a")
    t, T = rec.truth_poses("lidar")
    from ross.sensors.poses import write_kitti_poses

    write_kitti_poses(tmp_path / "seq_a.kitti", T)
    np.savetxt(tmp_path / "seq_a.times", t / 1e6, fmt="%.6f")
    cfg = _cfg(bags, tmp_path / "from_bag", source="rosbag", grid={"size_px": 64, "resolution_m": 0.5},
               odometry={"kind": "poses_file", "path": str(tmp_path / "{sequence}.kitti"),
                         "times": str(tmp_path / "{sequence}.times")})
    bag_out, _ = generate_labels(cfg)
    with h5py.File(folder_out / "seq_a.h5") as a, h5py.File(bag_out / "seq_a.h5") as b:
        assert "truth" not in b
        for key in ("timestamp", "label", "valid", "radar"):
            np.testing.assert_array_equal(a[key][:], b[key][:], err_msg=key)
        np.testing.assert_allclose(a["pose"][:], b["pose"][:], atol=1e-5)


def test_a_bag_without_the_topics_asked_for(raw, tmp_path):
    bags = tmp_path / "bags"
    write_sequence_bag(raw / "seq_a", bags / "seq_a")
    cfg = _cfg(bags, tmp_path / "out", source={"kind": "rosbag", "topics": {"lidar": "/os1/points"}},
               grid={"size_px": 64, "resolution_m": 0.5})
    with pytest.raises(RossDataError, match="lacks the topics asked for: lidar=/os1/points"):
        generate_labels(cfg)
    assert _listing(tmp_path / "out") == []


class _Broken(TwinRecording):
    """A twin recording with one defect injected into its scans."""

    defect = ""

    def lidar_sweeps(self):
        for k, scan in enumerate(super().lidar_sweeps()):
            if k == 2 and self.defect == "empty_lidar":
                scan.points, scan.time_offset_us, scan.labels = scan.points[:0], scan.time_offset_us[:0], scan.labels[:0]
            if k == 2 and self.defect == "nan":
                scan.points = scan.points.copy()
                scan.points[5, 0] = np.nan
            yield scan

    def radar_scans(self):
        for k, scan in enumerate(super().radar_scans()):
            if self.defect == "late_radar":
                scan.azimuth_time_us = scan.azimuth_time_us + 3_600_000_000
            if k == 2 and self.defect == "azimuths":
                scan = copy.copy(scan)
                scan.power, scan.azimuth_rad = scan.power[:-3], scan.azimuth_rad[:-3]
                scan.azimuth_time_us = scan.azimuth_time_us[:-3]
            if k == 1 and self.defect == "empty_radar":
                scan = copy.copy(scan)
                scan.power = scan.power[:, :0]
            yield scan


@pytest.mark.parametrize("defect, message", [
    ("empty_lidar", "empty scan"),
    ("nan", "NaN/inf coordinates"),
    ("late_radar", "lidar and radar times do not overlap"),
    ("azimuths", "azimuth count of a sequence must not change"),
    ("empty_radar", "empty scan"),
])
def test_bad_scans_give_one_clear_error_and_no_file(raw, tmp_path, defect, message):
    rec = _Broken(raw / "seq_a")
    rec.defect = defect
    out = tmp_path / "seq_a.h5"
    with pytest.raises(RossDataError, match=message):
        P.process_sequence(rec, _cfg(raw, tmp_path), out)
    assert list(tmp_path.iterdir()) == []


def test_nan_points_can_be_dropped_on_request(raw, tmp_path):
    rec = _Broken(raw / "seq_a")
    rec.defect = "nan"
    cfg = _cfg(raw, tmp_path)
    cfg["accumulate"]["drop_nonfinite"] = True
    stats = P.process_sequence(rec, cfg, tmp_path / "seq_a.h5")
    assert stats.scans == 5


def test_an_extrinsic_that_is_not_rigid(raw, tmp_path):
    import shutil

    bad = tmp_path / "raw"
    shutil.copytree(raw / "seq_a", bad / "seq_a")
    calib = yaml.safe_load((bad / "seq_a" / "calib.yaml").read_text())
    calib["T_radar_lidar"][0][0] = 1.3  # scaled: not a rotation
    write_yaml(bad / "seq_a" / "calib.yaml", calib)
    with pytest.raises(RossDataError, match="T_radar_lidar is not a rigid transform"):
        generate_labels(_cfg(bad, tmp_path / "out"))
    assert _listing(tmp_path / "out") == []


def test_odometry_that_does_not_overlap_the_lidar(raw, tmp_path):
    rec = TwinRecording(raw / "seq_a")
    t, T = rec.truth_poses("lidar")
    from ross.sensors.poses import write_stamped_poses

    write_stamped_poses(tmp_path / "late.txt", t + 3_600_000_000, T)
    cfg = _cfg(raw, tmp_path / "out", sequences=["seq_a"],
               odometry={"kind": "poses_file", "format": "stamped", "path": str(tmp_path / "late.txt")})
    with pytest.raises(RossDataError, match="no lidar sweep lies within the odometry's time span"):
        generate_labels(cfg)
    assert _listing(tmp_path / "out") == []


def test_window_mode_and_motion_compensation_run(raw, tmp_path):
    cfg = _cfg(raw, tmp_path / "w", sequences=["seq_a"], accumulate={"window_s": 0.5},
               radar={"motion_compensation": False})
    out, summary = generate_labels(cfg)
    assert summary["sequences"]["seq_a"]["scans"] == 5
    report = json.loads((out / "labels_report.json").read_text())
    assert gate_failures(report["overall_cls3"], **WINDOW_GATES) == []


def test_ross_labels_command_and_bad_overrides(raw, tmp_path, capsys):
    from ross.cli import main

    rc = main(["labels", "source=twin", f"raw_dir={raw}", f"out_dir={tmp_path / 'cli'}", "odometry=truth",
               "lidar_labels=file", "projection=beam_highest", "workers=1", "progress=false"])
    assert rc == 0 and (tmp_path / "cli" / "seq_b.h5").is_file()
    line = next(x for x in capsys.readouterr().out.splitlines() if "cls3" in x)
    # per-class IoU and mIoU first, agreement beside them
    assert line.index("IoU ground") < line.index("bushes") < line.index("obstacles") < line.index("mIoU") \
        < line.index("agreement"), line
    assert main(["labels", f"raw_dir={tmp_path / 'nowhere'}", f"out_dir={tmp_path / 'x'}"]) == 2
    assert "raw data folder not found" in capsys.readouterr().err
    with pytest.raises(RossConfigError, match="nonsense"):
        compose_labels(["projection=nonsense"])
    assert main(["labels", "source=bogus", f"raw_dir={raw}", f"out_dir={tmp_path / 'x'}"]) == 2
    assert "bogus" in capsys.readouterr().err
    with pytest.raises(RossConfigError, match="projection.rule"):
        P.ProjectionConfig.from_config({"rule": "nonsense"})


def test_ensure_dataset_with_the_twin_data_config(raw, tmp_path, monkeypatch):
    from ross.config import compose

    cfg = compose("train", ["data=twin", f"paths.data_dir={tmp_path}"])
    from omegaconf import OmegaConf

    data = OmegaConf.to_container(cfg.data, resolve=True)
    assert data["root"] == f"{tmp_path}/twin/default/h5"
    assert data["generate"]["raw_dir"] == f"{tmp_path}/twin/default/raw"
    # a raw folder that is already complete is used as is (no twin run); labels come next
    import shutil

    shutil.copytree(raw, data["generate"]["raw_dir"])
    called = []
    monkeypatch.setattr("ross.sim.generate", lambda *a, **k: called.append(a))
    # data=twin labels through the rig's calibration (source.extrinsics=calibrated): its session
    # is calibrated first and label generation reads the file it returns
    assert data["generate"]["source"]["extrinsics"] == "calibrated"
    calibrated = []

    def fake_calibration(raw_dir, sim):
        calibrated.append((Path(raw_dir), sim["preset"], sim["seed"]))
        out = tmp_path / "calib_estimated.yaml"
        shutil.copy(Path(raw_dir) / "seq_a" / "calib.yaml", out)
        return out

    monkeypatch.setattr("ross.calib.twin_session.twin_calibration", fake_calibration)
    node = dict(data["generate"], workers=1, progress=False)
    assert ensure_dataset(node) == Path(data["root"])
    assert not called and (Path(data["root"]) / "seq_a.h5").is_file()
    assert calibrated == [(Path(data["generate"]["raw_dir"]), "default", 0)]
    # an incomplete raw folder asks the twin for it
    (Path(data["generate"]["raw_dir"]) / "seq_b" / "meta.yaml").unlink()

    def fake_generate(out_dir, preset, seed, overrides):
        called.append((preset, seed))
        write_synthetic_sequence(Path(out_dir) / "seq_b_new", radar_scans=2)
        (Path(out_dir) / "seq_b" / "meta.yaml").write_text((Path(out_dir) / "seq_a" / "meta.yaml").read_text())

    monkeypatch.setattr("ross.sim.generate", fake_generate)
    ensure_dataset(node)
    assert called == [("default", 0)]


def test_the_twin_entry_point_stays_a_function():
    import importlib

    import ross.sim

    importlib.import_module("ross.sim.generator")
    assert callable(ross.sim.generate) and ross.sim.generate.__module__ == "ross.sim.generator"


def test_extrinsics_choice_nominal_truth_or_a_calibration_file(raw, tmp_path):
    from ross.datasets.labelgen.extrinsics import radar_lidar_extrinsic
    from ross.geometry import from_xyz_rpy

    rec = TwinRecording(raw / "seq_a")
    assert np.array_equal(radar_lidar_extrinsic(rec, {"extrinsics": "nominal"}), rec.calib.T_radar_lidar)
    assert np.array_equal(radar_lidar_extrinsic(rec, {}), rec.calib.T_radar_lidar)
    assert np.array_equal(radar_lidar_extrinsic(rec, {"extrinsics": "truth"}), rec.truth_calib.T_radar_lidar)
    T = from_xyz_rpy(-0.31, 0.02, 0.41, 0.01, -0.02, 0.05)  # a calibration file is what it says
    (tmp_path / "est.yaml").write_text(f"T_radar_lidar: {T.tolist()}\n")
    assert np.allclose(radar_lidar_extrinsic(rec, {"extrinsics": str(tmp_path / "est.yaml")}), T)
    with pytest.raises(RossConfigError, match="no such file"):
        radar_lidar_extrinsic(rec, {"extrinsics": str(tmp_path / "missing.yaml")})
    with pytest.raises(RossConfigError, match="ross calib"):
        radar_lidar_extrinsic(rec, {"extrinsics": "calibrated"})  # only data=twin resolves it
    # the file's content is part of a sequence's hash: a new calibration rebuilds the labels
    cfg = {"source": {"kind": "twin", "extrinsics": str(tmp_path / "est.yaml")}}
    h1 = config_hash(cfg, rec)
    (tmp_path / "est.yaml").write_text(f"T_radar_lidar: {from_xyz_rpy(-0.3, 0, 0.4, 0, 0, 0.06).tolist()}\n")
    assert config_hash(cfg, rec) != h1


def test_age_channel_and_refinement_stage(raw, labelled, tmp_path):
    """age=true writes /age (0 where the scan's own sweeps saw the pixel, NaN where not valid) and
    leaves label, valid and radar as they were; refine=consistency rewrites only valid labels; both
    change the config hash, and the defaults keep it (files made before them stay fresh)."""
    plain_out, _ = labelled
    out = tmp_path / "aged"
    generate_labels(_cfg(raw, out, age=True))
    with h5py.File(out / "seq_a.h5") as f, h5py.File(plain_out / "seq_a.h5") as g:
        assert validate_sequence_file(out / "seq_a.h5").has_age
        for name in ("label", "valid", "radar"):
            assert np.array_equal(f[name][:], g[name][:]), name
        age, valid = f["age"][:].astype(np.float32), f["valid"][:]
        assert np.isnan(age[~valid]).all() and np.isfinite(age[valid]).all()
        assert (age[valid] >= 0).all() and (age[valid] == 0).mean() > 0.3
        # the scan at the start sees ahead what later sweeps saw: some of its pixels are older than a sweep
        assert np.nanmax(age) > 0.1
        h_age = json.loads(f.attrs["config"])["hash"]
        h_plain = json.loads(g.attrs["config"])["hash"]
    assert h_age != h_plain
    assert config_hash(_cfg(raw, out, refine="none"), TwinRecording(raw / "seq_a")) == h_plain
    ref = tmp_path / "refined"
    _, summary = generate_labels(_cfg(raw, ref, refine={"kind": "consistency", "cell_m": None, "min_votes": 2,
                                                         "min_share": 0.5}))
    assert sum(summary["sequences"][n]["refined_pixels"] for n in ("seq_a", "seq_b")) > 0
    for name in ("seq_a", "seq_b"):  # the report scores the refined labels, not those before refinement
        assert summary["sequences"][name]["fidelity_cls3"] == sequence_fidelity(ref / f"{name}.h5")
    with h5py.File(ref / "seq_a.h5") as f, h5py.File(plain_out / "seq_a.h5") as g:
        assert np.array_equal(f["valid"][:], g["valid"][:])
        assert np.all(f["label"][:][~g["valid"][:]] == 0)
        assert json.loads(f.attrs["config"])["labelgen"]["refine"]["kind"] == "consistency"
    with pytest.raises(RossConfigError, match="options of refine: consistency, learned, none"):
        generate_labels(_cfg(raw, tmp_path / "bad", refine={"kind": "sharpen"}))
    assert not (tmp_path / "bad").exists() or not list((tmp_path / "bad").glob("*.h5"))


def test_the_longest_sequences_start_first_and_the_summary_keeps_their_order(tmp_path, monkeypatch):
    """On more sequences than workers the long ones start first (the last to start are short, so the
    workers end together); the run's summary lists them as before."""
    from ross.datasets.labelgen import runner

    for name, n in (("a", 2), ("b", 4), ("c", 3)):
        write_synthetic_sequence(tmp_path / "raw" / name, radar_scans=n, seed=0)
    started = []

    def run_jobs(fn, jobs, **kw):
        started.extend(job[1] for job in jobs)
        return [{"name": job[1]} for job in jobs]

    monkeypatch.setattr(runner, "run_jobs", run_jobs)
    out = runner._run_all(_cfg(tmp_path / "raw", tmp_path / "h5"), [(n, tmp_path / f"{n}.h5") for n in "abc"])
    assert started == ["b", "c", "a"]
    assert list(out) == ["a", "b", "c"] and all(out[n]["name"] == n for n in out)
    assert runner.longest_first([5, None, 7, 5]) == [2, 0, 3, 1]
