"""Digital twin (ross.sim): formats, determinism, geometry truth, IMU, radar class statistics."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
import yaml

from ross.errors import RossError
from ross.geometry import interpolate_poses, invert, to_xyz_rpy
from ross.sensors.navtech import PolarToCartesian, encode_polar_png, xy_to_pixel
from ross.sensors.navtech_png import read_polar_png
from ross.sensors.twin_folder import TwinFolder
from ross.sim.config import fingerprint
from ross.sim.generator import generate, load_config
from ross.sim.sequence import build_sequence_world, mounting_error
from ross.taxonomy import BUSHES, GROUND, NAME_TO_ID, OBSTACLES, RELLIS_IDS

TINY = ["sequences.radar_scans=[2,2]", "sequences.train=1", "world.margin_m=30", "progress=false"]


@pytest.fixture(scope="session")
def quick(twin_quick: Path) -> Path:
    return twin_quick


def _poses_at(t_pose: np.ndarray, T: np.ndarray, t_us: np.ndarray) -> np.ndarray:
    """Poses at many repeated times (one interpolation per distinct time)."""
    u, inv = np.unique(t_us, return_inverse=True)
    return interpolate_poses(t_pose, T, u)[inv]


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha1(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_same_seed_same_bytes_any_workers(tmp_path):
    a = generate(tmp_path / "a", preset="quick", seed=5, overrides=TINY + ["workers=1"])
    b = generate(tmp_path / "b", preset="quick", seed=5, overrides=TINY + ["workers=2"])
    da, db = _digest(tmp_path / "a"), _digest(tmp_path / "b")
    assert len(a) == len(b) == 2 and da == db and len(da) > 20
    generate(tmp_path / "c", preset="quick", seed=6, overrides=TINY)
    dc = _digest(tmp_path / "c")
    assert dc["seq_00/imu.csv"] != da["seq_00/imu.csv"]


def test_layout_and_round_trips(quick):
    splits = yaml.safe_load((quick / "splits.yaml").read_text())
    assert splits == {"train": ["seq_00"], "val": ["seq_01"]}
    seq = TwinFolder(quick / "seq_00")
    assert {"preset", "seed", "config", "version", "truth_grid"} <= set(seq.meta)
    assert seq.meta["preset"] == "quick" and seq.meta["truth_grid"] == {"size_px": 64, "resolution_m": 0.5}
    assert len(seq.radar_stamps_us) == 8 and len(seq.lidar_stamps_us) >= 20
    r = seq.calib.radar
    scan = seq.read_radar(int(seq.radar_stamps_us[0]))
    assert scan.power.dtype == np.uint16 and scan.power.shape == (r["azimuths"], r["bins"]) == (400, scan.num_bins)
    assert scan.stamp_us == seq.radar_stamps_us[0]
    assert np.all(np.diff(scan.azimuth_time_us) > 0) and np.all(np.diff(scan.encoder) > 0)  # clockwise counts
    gaps = np.diff(scan.encoder)
    assert gaps.min() < 14 < gaps.max()  # measured, jittered encoder angles
    again = read_polar_png(quick / "seq_00" / "radar" / f"{scan.stamp_us}.png", resolution_m=r["resolution_m"])
    assert np.array_equal(encode_polar_png(again), encode_polar_png(scan))
    assert scan.max_range_m >= 64 * 0.5 / 2 * np.sqrt(2)
    lid = seq.read_lidar(int(seq.lidar_stamps_us[0]))
    assert lid.points.shape == (128 * 1024, 4) and lid.points.dtype == np.float32
    assert lid.time_offset_us.dtype == np.int32 and 0 == lid.time_offset_us.min() and lid.time_offset_us.max() < 100000
    ret = lid.returns()
    assert 0.2 < ret.mean() < 0.95
    assert np.all(lid.points[~ret] == 0) and np.all(lid.labels[~ret] == 0)
    assert set(np.unique(lid.labels).tolist()) <= set(RELLIS_IDS)
    rng_m = np.linalg.norm(lid.points[ret, :3], axis=1)
    assert rng_m.min() >= 0.29 and rng_m.max() <= 120.1
    imu = seq.read_imu()
    assert np.all(np.diff(imu.t_us) == 5000) and imu.gyro.shape == imu.accel.shape == (len(imu.t_us), 3)
    for sensor in ("radar", "lidar", "imu", "base"):
        t, T = seq.truth_poses(sensor)
        assert np.array_equal(t, imu.t_us) and T.shape == (len(t), 4, 4)
        assert t[0] <= scan.azimuth_time_us[0] and t[-1] >= lid.stamp_us + int(lid.time_offset_us.max())
    lab = seq.read_truth_radar_label(scan.stamp_us)
    assert lab.shape == (64, 64) and lab.dtype == np.uint8 and set(np.unique(lab).tolist()) <= set(RELLIS_IDS)
    # calibration: the true radar mount is the nominal one @ the seed's mounting error E (up to the
    # recorded calib's own ~1 cm / 0.2 deg); LIDAR above and behind the RADAR
    Tt, Tn = seq.truth_calib.T_radar_lidar, seq.calib.T_radar_lidar
    assert 0.3 <= Tt[2, 3] <= 0.5 and -0.5 <= Tt[0, 3] <= -0.2
    E = mounting_error(load_config(["preset=quick", "out_dir=x"]).mounting, int(seq.meta["seed"]))
    assert np.degrees(abs(to_xyz_rpy(E)[5])) > 0.3  # a real-rig error, not a ~0.2 deg one
    d = invert(E @ Tt) @ Tn  # the true T_radar_lidar is inv(E) @ the nominal one
    assert 0 < np.linalg.norm(d[:3, 3]) < 0.04 and np.degrees(np.arccos(np.clip((np.trace(d[:3, :3]) - 1) / 2, -1, 1))) < 0.6
    # truth poses: T_world_lidar = T_world_radar @ T_radar_lidar at every time
    _, Tr = seq.truth_poses("radar")
    _, Tl = seq.truth_poses("lidar")
    assert np.allclose(Tr @ Tt, Tl, atol=1e-6)


def test_ground_points_lie_on_terrain(quick):
    cfg = load_config(["preset=quick", f"out_dir={quick}"])
    world, _, _, _ = build_sequence_world(cfg, 0, 0)
    seq = TwinFolder(quick / "seq_00")
    t_pose, T_wl = seq.truth_poses("lidar")
    ground_ids = [NAME_TO_ID[n] for n in GROUND]
    for stamp in seq.lidar_stamps_us[::7]:
        lid = seq.read_lidar(int(stamp))
        m = np.isin(lid.labels, ground_ids) & lid.returns()
        assert m.sum() > 10000
        T = _poses_at(t_pose, T_wl, lid.stamp_us + lid.time_offset_us[m].astype(np.int64))
        p = np.einsum("nij,nj->ni", T[:, :3, :3], lid.points[m, :3].astype(float)) + T[:, :3, 3]
        dz = p[:, 2] - world.terrain.height_at(p[:, 0], p[:, 1])
        assert np.percentile(np.abs(dz), 99) < 0.1, np.percentile(np.abs(dz), [50, 99])
        assert np.all(np.isin(world.terrain.material_at(p[:, 0], p[:, 1]), ground_ids))


def test_imu_integration_follows_truth(quick):
    seq = TwinFolder(quick / "seq_01")
    imu = seq.read_imu()
    t_us, T = seq.truth_poses("imu")
    t = (t_us - t_us[0]) * 1e-6
    k0, n = 20, 200  # 1 s at 200 Hz
    dt = np.diff(t)
    v = (T[k0 + 1, :3, 3] - T[k0 - 1, :3, 3]) / (t[k0 + 1] - t[k0 - 1])
    R, p = T[k0, :3, :3].copy(), T[k0, :3, 3].copy()
    from scipy.spatial.transform import Rotation

    g = np.array([0.0, 0.0, -9.81])
    for k in range(k0, k0 + n):
        a = R @ imu.accel[k] + g
        p = p + v * dt[k] + 0.5 * a * dt[k] ** 2
        v = v + a * dt[k]
        R = R @ Rotation.from_rotvec(0.5 * (imu.gyro[k] + imu.gyro[k + 1]) * dt[k]).as_matrix()
    err_p = np.linalg.norm(p - T[k0 + n, :3, 3])
    err_r = np.degrees(np.linalg.norm(Rotation.from_matrix(R.T @ T[k0 + n, :3, :3]).as_rotvec()))
    travelled = np.linalg.norm(T[k0 + n, :3, 3] - T[k0, :3, 3])
    assert travelled > 0.8  # it moved
    assert err_p < 0.15 and err_r < 0.5, (err_p, err_r)


def _class_values(quick: Path) -> dict[str, np.ndarray]:
    """Cartesian radar values per merged class on covered pixels (lidar sees them, truth known)."""
    groups = {"ground": GROUND, "bushes": BUSHES, "obstacles": OBSTACLES}
    grp = np.full(256, -1)
    for gi, names in enumerate(groups.values()):
        for n in names:
            grp[NAME_TO_ID[n]] = gi
    vals: dict[str, list] = {k: [] for k in groups}
    for name in ("seq_00", "seq_01"):
        seq = TwinFolder(quick / name)
        size, res = seq.meta["truth_grid"]["size_px"], seq.meta["truth_grid"]["resolution_m"]
        p2c = PolarToCartesian(size, res)
        t_pose, T_wr = seq.truth_poses("radar")
        _, T_wl = seq.truth_poses("lidar")
        world_pts = []
        for stamp in seq.lidar_stamps_us[::2]:  # 5 Hz of sweeps: the same coverage, half the work
            lid = seq.read_lidar(int(stamp), with_labels=False)
            m = lid.returns()
            T = _poses_at(t_pose, T_wl, lid.stamp_us + lid.time_offset_us[m].astype(np.int64))
            world_pts.append(np.einsum("nij,nj->ni", T[:, :3, :3], lid.points[m, :3].astype(float)) + T[:, :3, 3])
        world_pts = np.concatenate(world_pts)
        for stamp in seq.radar_stamps_us:
            scan = seq.read_radar(int(stamp))
            img = p2c(scan)
            lab = seq.read_truth_radar_label(int(stamp))
            Tr = interpolate_poses(t_pose, T_wr, [int(stamp)])[0]
            q = (world_pts - Tr[:3, 3]) @ Tr[:3, :3]
            row, col = xy_to_pixel(q[:, 0], q[:, 1], size, res)
            ok = (row >= 0) & (row < size) & (col >= 0) & (col < size)
            covered = np.zeros((size, size), bool)
            covered[row[ok], col[ok]] = True
            g = grp[lab]
            for gi, k in enumerate(groups):
                vals[k].append(img[covered & (g == gi)])
    return {k: np.concatenate(v).astype(float) for k, v in vals.items()}


def _best_balanced_accuracy(a: np.ndarray, b: np.ndarray) -> float:
    th = np.arange(0, 65536, 250)
    fa = np.searchsorted(np.sort(a), th) / len(a)
    fb = np.searchsorted(np.sort(b), th) / len(b)
    acc = (fa + 1 - fb) / 2
    return float(np.max(np.maximum(acc, 1 - acc)))


def test_radar_class_statistics_reproduce_fig5(quick):
    v = _class_values(quick)
    assert all(len(x) > 300 for x in v.values()), {k: len(x) for k, x in v.items()}
    edges = np.arange(0, 65536 + 2000, 2000)
    hist = {k: np.histogram(x, edges)[0] / len(x) for k, x in v.items()}
    for k, x in v.items():  # most values of every class lie in 10000-30000 (Fig. 5) ...
        share = np.mean((x >= 10000) & (x <= 30000))
        assert share >= (0.6 if k != "obstacles" else 0.5), (k, share)  # ... obstacles' faces reach higher
    assert np.minimum(hist["ground"], hist["bushes"]).sum() >= 0.5  # ground and bushes overlap strongly
    o = v["obstacles"]
    q25, q75 = np.percentile(o, [25, 75])
    assert q75 - q25 >= 6000  # obstacles spread over the range ...
    inside = o[(o >= 10000) & (o <= 30000)]
    assert np.histogram(inside, np.arange(10000, 30001, 2000))[0].max() / len(inside) <= 0.25  # ... roughly evenly
    for a, b in (("ground", "bushes"), ("ground", "obstacles"), ("bushes", "obstacles")):
        assert _best_balanced_accuracy(v[a], v[b]) <= 0.8, (a, b)  # no single threshold separates them


def test_bad_inputs_each_one_clear_error(tmp_path):
    with pytest.raises(RossError, match="unknown preset"):
        load_config(["preset=nope", f"out_dir={tmp_path}"])
    with pytest.raises(RossError, match="size_px"):
        load_config(["preset=quick", f"out_dir={tmp_path}", "truth_grid.size_px=0"])
    with pytest.raises(RossError, match=r"radar_scans\[0\]"):
        load_config(["preset=quick", f"out_dir={tmp_path}", "sequences.radar_scans=[-3,2]"])
    with pytest.raises(RossError, match="out_dir"):
        load_config(["preset=quick"])
    with pytest.raises(RossError, match="trajectory.mode='spiral'"):
        load_config(["preset=quick", f"out_dir={tmp_path}", "trajectory.mode=spiral"])
    with pytest.raises(RossError, match="needs trajectory.file"):
        load_config(["preset=quick", f"out_dir={tmp_path}", "trajectory.mode=file"])
    bad = tmp_path / "traj.txt"
    bad.write_text("1 2 3\n4 5 6\n")
    with pytest.raises(RossError, match="traj.txt"):
        load_config(["preset=quick", f"out_dir={tmp_path}", f"trajectory.file={bad}"])


def test_resume_refuse_and_overwrite(tmp_path):
    out = tmp_path / "out"
    generate(out, preset="quick", seed=1, overrides=TINY)
    done = out / "seq_01" / "meta.yaml"
    mtime = done.stat().st_mtime_ns
    (out / "seq_00" / "meta.yaml").unlink()  # a killed run: seq_00 incomplete
    (out / "seq_00" / "imu.csv").write_text("garbage")
    generate(out, preset="quick", seed=1, overrides=TINY)
    assert (out / "seq_00" / "meta.yaml").is_file() and done.stat().st_mtime_ns == mtime
    TwinFolder(out / "seq_00").read_imu()
    with pytest.raises(RossError, match="different configuration"):
        generate(out, preset="quick", seed=2, overrides=TINY)
    stale_bag = out / "rosbag2" / "seq_00" / "seq_00.mcap"  # an export of the old configuration
    stale_bag.parent.mkdir(parents=True)
    stale_bag.write_bytes(b"old")
    generate(out, preset="quick", seed=2, overrides=TINY + ["overwrite=true"])
    assert TwinFolder(out / "seq_01").meta["seed"] == 2
    assert not stale_bag.exists()  # not kept beside sequences it no longer matches


def _replayed_error(seq: TwinFolder, path: Path, start_s: float) -> float:
    """Largest distance (m) between a sequence's base positions and the file's stretch from ``start_s``."""
    from ross.sensors.poses import read_stamped_poses

    t, T = seq.truth_poses("base")
    ft, fp = read_stamped_poses(path)
    rel = (ft - ft[0]) * 1e-6 - start_s
    sel = (rel >= 0) & (rel <= (t[-1] - t[0]) * 1e-6)
    ref = fp[sel, :2, 3] - np.array([np.interp(0.0, rel, fp[:, k, 3]) for k in range(2)])
    at = np.column_stack([np.interp(rel[sel], (t - t[0]) * 1e-6, T[:, k, 3]) for k in range(2)])
    return float(np.max(np.linalg.norm(at - ref, axis=1)))


def test_replay_real_warthog_trajectory(tmp_path, realdata, capsys):
    """Each sequence replays its own stretch of the file, after the drive's 6.5 s standstill, and
    meta.yaml and the console say which (issue 12, item 7)."""
    from ross.cli import main as ross_main

    path = realdata / "utias_warthog_offroad_radar_odom" / "grassy_t2.txt"
    assert ross_main(["sim", "preset=quick", "seed=0", f"out_dir={tmp_path / 'r'}", "sequences.radar_scans=[12,12]",
                      "sequences.train=1", f"trajectory.file={path}", "progress=false", "lidar.columns=512"]) == 0
    out = [tmp_path / "r" / "seq_00", tmp_path / "r" / "seq_01"]
    metas = [TwinFolder(p).meta for p in out]
    printed = capsys.readouterr().out.splitlines()
    for p, meta in zip(out, metas):
        tr = meta["trajectory"]
        assert (f"ross sim: {p.name} replays {path.resolve()} from {tr['start_s']:.2f} to {tr['end_s']:.2f} s "
                f"({tr['start_from']})") in printed
    span = 0.3 * 2 + 12 * 0.25 + 0.2  # lead before and after, 12 scans at 4 Hz, 0.2 s margin
    first = metas[0]["trajectory"]
    assert first["mode"] == "file" and first["file"] == str(path.resolve())
    assert first["start_from"] == f"auto: {first['first_start_s']:.2f} s of standstill skipped"
    assert 5.5 < first["first_start_s"] < 6.7 and first["start_s"] == first["first_start_s"]
    assert metas[1]["trajectory"]["start_s"] == pytest.approx(first["start_s"] + span)
    assert metas[0]["config"]["trajectory"]["mode"] == "file"  # the mode actually used, not the default random
    for p, meta in zip(out, metas):
        seq = TwinFolder(p)
        assert _replayed_error(seq, path, meta["trajectory"]["start_s"]) < 0.3
        t, T = seq.truth_poses("base")
        assert np.linalg.norm(T[-1, :2, 3] - T[0, :2, 3]) > 2.0  # the vehicle drives: no standstill replayed
        assert np.all(np.abs(np.linalg.det(T[:, :3, :3]) - 1) < 1e-6)


def test_replay_start_and_its_errors(tmp_path, realdata):
    path = realdata / "utias_warthog_offroad_radar_odom" / "grassy_t2.txt"
    base = ["preset=quick", f"out_dir={tmp_path}", f"trajectory.file={path}"]
    cfg = load_config([*base, "trajectory.start_s=20"])
    from ross.sim.sequence import replay_window_of

    w0, w1 = replay_window_of(cfg, 0), replay_window_of(cfg, 1)
    assert (w0.start_s, w0.start_from) == (20.0, "trajectory.start_s") and w1.start_s == pytest.approx(w0.end_s)
    with pytest.raises(RossError) as e:
        load_config([*base, "trajectory.start_s=185"])
    assert str(e.value) == (f"{path}: trajectory lasts 189.4 s; sequence 1 needs 187.8 to 190.6 s (replay from "
                            "185.0 s, after 2.8 s of earlier sequences): ask for fewer radar scans or sequences, or an "
                            "earlier trajectory.start_s")
    with pytest.raises(RossError, match="trajectory.start_s=-1: expected seconds >= 0 or auto"):
        load_config([*base, "trajectory.start_s=-1"])
    with pytest.raises(RossError, match="trajectory.mode=stops and trajectory.file are exclusive"):
        load_config([*base, "trajectory.mode=stops"])
    planned = fingerprint(load_config(["preset=quick", f"out_dir={tmp_path}"]))
    assert "start_s" not in planned["trajectory"] and planned["trajectory"]["mode"] == "random"


def test_calib_scene_reflectors_stand_out(tmp_path):
    # the scene's physics with the nominal mount: the preset's mounting error tilts the beam away
    # from the far reflector (measured 33 k instead of 46 k peak power), which ross calib must handle
    nominal = ["sequences.radar_scans=[2]", "~mounting.error"]
    out = generate(tmp_path / "c", preset="calib", seed=0, overrides=[*nominal, "progress=false"])
    seq = TwinFolder(out[0])
    cfg = load_config(["preset=calib", f"out_dir={tmp_path / 'c'}", *nominal])
    world, _, _, _ = build_sequence_world(cfg, 0, 0)
    refl = np.array(cfg.calib_scene.reflectors, dtype=float)
    z = world.terrain.height_at(refl[:, 0], refl[:, 1]) + refl[:, 2]
    centres = np.column_stack([refl[:, :2], z])
    size, res = seq.meta["truth_grid"]["size_px"], seq.meta["truth_grid"]["resolution_m"]
    stamp = int(seq.radar_stamps_us[0])
    img = PolarToCartesian(size, res)(seq.read_radar(stamp)).astype(float)
    t_pose, T_wr = seq.truth_poses("radar")
    Tr = interpolate_poses(t_pose, T_wr, [stamp])[0]
    q = (centres - Tr[:3, 3]) @ Tr[:3, :3]
    row, col = xy_to_pixel(q[:, 0], q[:, 1], size, res)
    for i, j in zip(row, col):
        assert img[i - 2:i + 3, j - 2:j + 3].max() > max(np.percentile(img, 99.5), 35000)
    lid = seq.read_lidar(int(seq.lidar_stamps_us[0]))
    _, T_wl = seq.truth_poses("lidar")
    m = lid.returns()
    T = _poses_at(t_pose, T_wl, lid.stamp_us + lid.time_offset_us[m].astype(np.int64))
    p = np.einsum("nij,nj->ni", T[:, :3, :3], lid.points[m, :3].astype(float)) + T[:, :3, 3]
    for c in centres:
        near = np.linalg.norm(p - c, axis=1) < 0.3
        assert near.sum() >= 5
        assert np.median(lid.points[m][near, 3]) > 150 and np.all(lid.labels[m][near] == NAME_TO_ID["object"])


def test_trajectory_avoids_obstacles_and_follows_terrain(quick):
    cfg = load_config(["preset=quick", f"out_dir={quick}"])
    for index in (0, 1):
        world, t_us, T_wb, _ = build_sequence_world(cfg, 0, index)
        ras = world.raster
        iy, ix = np.nonzero(np.isfinite(ras.top))
        obj = np.column_stack([ras.x0 + ix * ras.res, ras.y0 + iy * ras.res])
        low = ras.bottom[iy, ix] - world.terrain.height_at(obj[:, 0], obj[:, 1]) < 2.0  # canopies may overhang
        obj = obj[low]
        path = T_wb[::10, :2, 3]
        d = np.min(np.linalg.norm(obj[:, None, :] - path[None, :, :], axis=2))
        assert d > float(cfg.world.clearance_m) - 0.5  # no object on the way
        speed = np.linalg.norm(np.diff(T_wb[:, :2, 3], axis=0), axis=1) / np.diff(t_us * 1e-6)
        assert 0.8 < np.median(speed) < 4.2 and speed.max() < 4.5
        z = world.terrain.height_at(T_wb[:, 0, 3], T_wb[:, 1, 3])
        assert np.max(np.abs(T_wb[:, 2, 3] - z)) < 0.15  # on the ground
        up = T_wb[:, :3, 2]
        n = world.terrain.normal_at(T_wb[:, 0, 3], T_wb[:, 1, 3])
        assert np.degrees(np.arccos(np.clip(np.sum(up * n, axis=1), -1, 1))).max() < 6.0  # roll/pitch from it


def _trail_world(tmp_path: Path):
    cfg = load_config(["preset=study", f"out_dir={tmp_path}", "sequences.radar_scans=[12]", "sequences.train=1",
                       "world.margin_m=30"])
    return cfg, *build_sequence_world(cfg, 0, 0)


def test_trail_world_is_a_wooded_course(tmp_path):
    """Conifers whose canopies reach near the ground, bushes in patches, fallen logs; none on the path."""
    cfg, world, _, T_wb, _ = _trail_world(tmp_path)
    assert world.scene_type == "trail"
    ell, ground_of = world.scene.ellipsoids, world.terrain.height_at
    bottom = ell.centre[:, 2] - ell.axes[:, 2] - ground_of(ell.centre[:, 0], ell.centre[:, 1])
    canopy = world.canopy
    assert canopy.sum() > 50 and (bottom[canopy] < 1.5).sum() > 0.5 * canopy.sum()  # conifer skirts
    bush = ell.label == NAME_TO_ID["bush"]
    xy = ell.xy[bush]
    gap = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 1e9
    assert bush.sum() > 50 and np.median(gap.min(1)) < 2.5  # patches, not a uniform scatter
    assert (world.scene.polytopes.label == NAME_TO_ID["log"]).sum() >= 3
    path = T_wb[::10, :2, 3]
    on_path = np.linalg.norm(xy[:, None] - path[None], axis=2).min(1) - ell.axes[bush, :2].max(1)
    assert on_path.min() > float(cfg.world.clearance_m) - 0.5


def test_lidar_enters_vegetation(tmp_path):
    """Returns on bushes lie inside the crown (an exponential depth), not on its surface."""
    from ross.sim.lidar import LidarModel, simulate_sweep
    from ross.sim.sequence import Rig

    cfg, world, t_us, T_wb, _ = _trail_world(tmp_path)
    T_wl = T_wb @ Rig.from_cfg(cfg.mounting).T_base_lidar
    ell = world.scene.ellipsoids
    bush = np.where(ell.label == NAME_TO_ID["bush"])[0]
    depth_ratio = {}
    for free_path in (0.0, 0.6):
        model = LidarModel.from_cfg(cfg.lidar)
        model.veg_free_path_m = free_path
        scan = simulate_sweep(world, model, t_us, T_wl, int(t_us[len(t_us) // 2]), np.random.default_rng(0))
        m = scan.returns() & (scan.labels == NAME_TO_ID["bush"])
        T = _poses_at(t_us, T_wl, scan.stamp_us + scan.time_offset_us[m].astype(np.int64))
        p = np.einsum("nij,nj->ni", T[:, :3, :3], scan.points[m, :3].astype(float)) + T[:, :3, 3]
        q = np.linalg.norm((p[:, None] - ell.centre[bush][None]) / ell.axes[bush][None], axis=2).min(1)
        assert len(q) > 100
        depth_ratio[free_path] = np.median(q)
    assert abs(depth_ratio[0.0] - 1.0) < 0.03 and depth_ratio[0.6] < 0.95


def test_twin_radar_looks_like_a_navtech_scan(tmp_path):
    """Polar statistics of a few `study` scans (the trail world) fall in the real samples' band:
    heavy-tailed strong returns, a clutter and noise floor, the real sensor's azimuth/range spread.
    Catches an incoherent or smoothed radar image (the VERSION 1 twin: skewness 0.15, kurtosis 1.75)."""
    from ross.analysis.radar_stats import mean_statistics, outside_band

    out = generate(tmp_path / "s", preset="study", seed=0,
                   overrides=["sequences.radar_scans=[3]", "sequences.train=1", "world.margin_m=40", "progress=false"])
    seq = TwinFolder(out[0])
    stats = mean_statistics(seq.read_radar(int(t)).power for t in seq.radar_stamps_us)
    assert outside_band(stats) == [], stats
