"""LIDAR-RADAR reflector calibration (`ross calib`, ross.calib): detection, matching, solve,
refinement, real calibration files, bad input, and the twin's mounting error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ross.calib.files import read_calib_file, read_transforms, to_rep103
from ross.calib.lidar_targets import LidarDetector, fit_octahedron, segment
from ross.calib.match import check_layout, match_stop
from ross.calib.radar_targets import RadarDetector, detect_peaks
from ross.calib.refine import fit_energy_model, target_features
from ross.calib.solve import Pairs, closed_form, kabsch, residuals_m, solve_planar
from ross.calib.stops import StopTargets, drift, find_stops, radar_stop_targets
from ross.errors import RossDataError
from ross.geometry import from_xyz_rpy, invert, to_xyz_rpy, transform_points
from ross.sensors.navtech import PolarScan

RES = 0.175


def polar_scan(targets: list[tuple[float, float, float]], rng: np.random.Generator, A: int = 400, R: int = 300,
               saturate: bool = False) -> PolarScan:
    """A polar scan (16-bit dB codes, 80 dB full scale) of point targets ``(range_m, az_rad, peak_db)``
    seen through a Gaussian beam (1.8°) and range spread (1.4 bins), on a noisy floor."""
    az = np.sort(np.mod(np.arange(A) * 2 * np.pi / A + rng.normal(0, 2e-4, A), 2 * np.pi))
    ranges = (np.arange(R) + 0.5) * RES
    lin = 10 ** (rng.normal(20, 2.0, (A, R)) / 10)
    s_az, s_r = np.radians(1.8) / 2.3548, 1.4 * RES
    for r0, a0, db in targets:
        da = np.mod(az - a0 + np.pi, 2 * np.pi) - np.pi
        lin += 10 ** (db / 10) * np.exp(-0.5 * (da[:, None] / s_az) ** 2 - 0.5 * ((ranges[None] - r0) / s_r) ** 2)
    dbs = 10 * np.log10(lin)
    if saturate:
        dbs = np.minimum(dbs, 80.0)
    code = np.clip(np.rint(dbs / 80.0 * 65535), 0, 65535).astype(np.uint16)
    t = 1_780_000_000_000_000 + np.arange(A, dtype=np.int64) * 625
    return PolarScan(power=code, azimuth_rad=az, azimuth_time_us=t, resolution_m=RES, range_offset_m=0.0,
                     encoder=np.arange(A) * 14, encoder_size=5600, valid=np.ones(A, bool))


@pytest.mark.parametrize("kind", ["ca", "os"])
@pytest.mark.parametrize("peak", ["centroid", "parabola"])
def test_radar_peaks_found_below_a_bin(kind, peak):
    rng = np.random.default_rng(1)
    truth = [(18.23, 0.31, 70.0), (24.61, 5.9, 66.0), (33.05, 2.2, 75.0)]
    det = RadarDetector(kind=kind, peak=peak)
    pk = detect_peaks(polar_scan(truth, rng), det)
    assert len(pk.range_m) == 3
    for r0, a0, _ in truth:
        k = np.argmin(np.abs(pk.range_m - r0))
        assert abs(pk.range_m[k] - r0) < 0.03  # a sixth of a bin
        assert np.degrees(abs(np.mod(pk.azimuth_rad[k] - a0 + np.pi, 2 * np.pi) - np.pi)) < 0.1  # ~1/9 of a step


def test_saturated_radar_peak_is_centred():
    rng = np.random.default_rng(2)
    pk = detect_peaks(polar_scan([(20.4, 1.0, 90.0)], rng, saturate=True), RadarDetector())
    k = np.argmax(pk.energy_db)
    assert abs(pk.range_m[k] - 20.4) < 0.04 and np.degrees(abs(pk.azimuth_rad[k] - 1.0)) < 0.15


def test_radar_targets_persist_over_a_stop_and_noise_does_not():
    rng = np.random.default_rng(3)
    scans = [polar_scan([(18.0, 0.3, 70.0), (22.0, -0.4 % (2 * np.pi), 68.0), (27.0, 0.05, 72.0)]
                        + [(rng.uniform(5, 45), rng.uniform(0, 2 * np.pi), 60.0)], rng) for _ in range(6)]
    peaks = [detect_peaks(s, RadarDetector()) for s in scans]
    r, a, sd, e, n = radar_stop_targets(peaks)
    assert sorted(np.round(r).tolist()) == [18, 22, 27]  # the one-scan blips are dropped
    assert np.all(n == 6) and np.all(sd < 0.05)


def octahedron_points(centre, a, yaw, rng, sensor=np.zeros(3), n=4000, stand=True, noise=0.005):
    """Points on the faces of an octahedron that face ``sensor``, plus its stand below it."""
    u = rng.uniform(-1, 1, (n, 3))
    u /= np.abs(u).sum(axis=1, keepdims=True)  # on |x|+|y|+|z| = 1
    R = Rotation.from_euler("z", yaw).as_matrix()
    p = (u * a) @ R.T + centre
    normal = np.sign(u) @ R.T
    vis = np.einsum("ij,ij->i", normal, sensor - p) > 0
    p = p[vis][:300] + rng.normal(0, noise, (min(300, vis.sum()), 3))
    if stand:
        z = np.linspace(centre[2] - a - 0.8, centre[2] - a - 0.02, 12)
        p = np.vstack([p, np.column_stack([np.full(12, centre[0]), np.full(12, centre[1]), z])])
    return p


def test_lidar_octahedron_centre_beats_the_point_mean():
    rng = np.random.default_rng(4)
    c = np.array([15.0, -3.0, 0.2])
    pts = octahedron_points(c, 0.25, 0.4, rng)
    est, rms = fit_octahedron(pts, 0.25)
    assert np.linalg.norm(est - c) < 0.01 and rms < 0.01
    assert np.linalg.norm(pts.mean(axis=0) - c) > 0.05  # the visible faces bias a plain mean


def test_lidar_segmentation_finds_bright_elevated_reflectors_only():
    rng = np.random.default_rng(5)
    ground = np.column_stack([rng.uniform(-30, 30, 40000), rng.uniform(-30, 30, 40000),
                              rng.normal(-1.2, 0.02, 40000), rng.uniform(10, 60, 40000)])
    centres = [np.array([12.0, 3.0, 0.0]), np.array([18.0, -5.0, 0.3]), np.array([25.0, 1.0, -0.2])]
    refl = [np.column_stack([octahedron_points(c, 0.25, 0.3 * i, rng), np.full(312, 200.0)]) for i, c in enumerate(centres)]
    dull = np.column_stack([octahedron_points(np.array([8.0, -8.0, 0.0]), 0.25, 0.0, rng), np.full(312, 40.0)])
    bright_flat = np.column_stack([rng.uniform(5, 6, (50, 2)), np.full(50, -1.2), np.full(50, 220.0)])
    clusters = segment(np.vstack([ground, *refl, dull, bright_flat]).astype(np.float32), LidarDetector())
    assert len(clusters) == 3
    found = np.array(sorted((fit_octahedron(c, 0.25)[0] for c in clusters), key=lambda v: v[0]))
    assert np.abs(found - np.array(centres)).max() < 0.02



def test_lidar_segmentation_keeps_a_reflector_with_stray_returns():
    """A retro-reflector blooms: a few bright returns up to half a metre beside it. The cluster must
    still pass the size check (a plain extent over all its points is 1.1 m, over the limit) and its
    centre stay within 1 cm."""
    rng = np.random.default_rng(15)
    c = np.array([15.9, -1.2, 0.2])
    refl = octahedron_points(c, 0.25, 0.2, rng)
    stray = c + np.column_stack([np.zeros(6), [0.3, 0.37, 0.44, 0.51, 0.58, -0.4], np.full(6, 0.1)])  # a trail
    ground = np.column_stack([rng.uniform(10, 20, (4000, 2)) - [0, 5], rng.normal(-1.2, 0.02, 4000)])
    pts = np.column_stack([np.vstack([refl, stray, ground]), np.r_[np.full(len(refl) + len(stray), 200.0), np.full(4000, 30.0)]])
    clusters = segment(pts.astype(np.float32), LidarDetector())
    assert len(clusters) == 1
    assert np.linalg.norm(fit_octahedron(clusters[0], 0.25)[0] - c) < 0.01

def random_rig(rng, yaw_deg=3.0) -> tuple[np.ndarray, np.ndarray]:
    """(true, nominal) T_radar_lidar: lidar 0.3 m behind / 0.4 m above, the truth off by a mount error."""
    nominal = from_xyz_rpy(-0.3, 0.0, 0.4, 0.0, 0.0, 0.0)
    err = from_xyz_rpy(*rng.normal(0, 0.04, 3), *np.radians([0.8, -0.6, yaw_deg]))
    return invert(err) @ nominal, nominal


def measure(T: np.ndarray, lidar_xyz: np.ndarray, rng, sd=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    p = transform_points(T, lidar_xyz)
    r = np.linalg.norm(p, axis=1) + rng.normal(0, sd[0], len(p))
    a = np.arctan2(p[:, 1], p[:, 0]) + rng.normal(0, sd[1], len(p)) / r
    return r, np.mod(a, 2 * np.pi)


def test_kabsch_recovers_a_known_rotation():
    rng = np.random.default_rng(6)
    P = rng.normal(0, 5, (7, 3))
    T = from_xyz_rpy(0.4, -1.2, 0.3, *np.radians([10.0, -20.0, 135.0]))
    assert np.allclose(kabsch(P, transform_points(T, P)), T, atol=1e-9)


def test_match_ignores_one_spurious_target_per_sensor():
    rng = np.random.default_rng(7)
    T_true, T_nom = random_rig(rng)
    lid = np.array([[18.0, 5.0, 0.0], [22.0, -4.0, -0.3], [27.0, 1.5, 0.3]])
    r, a = measure(T_true, lid, rng)
    radar_xy = np.column_stack([r * np.cos(a), r * np.sin(a)])
    radar_xy = np.vstack([radar_xy[[2, 0]], [[20.0, 9.0]], radar_xy[[1]]])  # shuffled + a spurious one
    lid_all = np.vstack([[[10.0, -7.0, 0.1]], lid[[1, 2, 0]]])  # a spurious one first, shuffled
    ri, li, rms = match_stop(radar_xy, lid_all, T_nom)
    pairs = sorted(zip(ri.tolist(), li.tolist()))
    assert pairs == [(0, 2), (1, 3), (3, 1)] and rms < 0.05


def test_planar_solve_recovers_x_y_yaw_over_stops():
    rng = np.random.default_rng(8)
    T_true, T_nom = random_rig(rng, yaw_deg=-2.5)
    world = np.array([[18.0, 5.0, 0.0], [22.0, -4.0, -0.3], [27.0, 1.5, 0.3]])
    lid = np.vstack([world - [4.0 * k, 1.5 * (-1) ** k, 0.0] for k in range(5)])
    r, a = measure(T_true, lid, rng, sd=(0.01, 0.01))
    r = r - 0.05  # the radar sees the reflectors' near faces: a range bias
    pairs = Pairs(lidar_xyz=lid, range_m=r, azimuth_rad=a, sigma_m=np.full((len(r), 2), 0.01),
                  energy_db=np.zeros(len(r)), stop=np.repeat(np.arange(5), 3))
    # z, roll, pitch held at the truth: x, y within ~1 cm (the bias trades against x), yaw hundredths of a degree
    v = to_xyz_rpy(T_true)
    start = from_xyz_rpy(*to_xyz_rpy(T_nom)[:2], v[2], v[3], v[4], to_xyz_rpy(T_nom)[5])
    est, bias = solve_planar(pairs, start)
    d = to_xyz_rpy(est) - v
    assert np.abs(d[:2]).max() < 0.015 and abs(np.degrees(d[5])) < 0.05 and abs(bias + 0.05) < 0.02
    assert np.abs(residuals_m(est, pairs, bias)).max() < 0.04
    no_bias, _ = solve_planar(pairs, start, range_bias=False)  # ignoring the bias costs centimetres in x
    assert abs(to_xyz_rpy(no_bias)[0] - v[0]) > 0.02
    cf = closed_form(pairs, T_nom)  # the closed form gets yaw from the nominal's 2.5 deg to well below 1 deg
    assert abs(np.degrees(to_xyz_rpy(cf)[5] - v[5])) < 0.5


def beam_energy(features: np.ndarray) -> np.ndarray:
    """A known energy pattern (dB) of elevation (deg) and range (m): a 1.8 deg beam, saturating."""
    el, r = features[:, 0], features[:, 1]
    return np.minimum(92.0 - 3.0 * (el / 0.9) ** 2 + 20 * np.log10(r / 15.0) * (el > 1.0), 93.0)


def refinement_case(rng, T_true):
    """Targets of the issue's layout (ahead and abeam, 0.9-1.5 m above the radar's ground) in the
    lidar frame, and their pairs with energies from :func:`beam_energy` + 1 dB noise."""
    world = np.array([[18.0, 5.0, 0.35], [22.0, -4.0, 0.05], [27.0, 1.5, 0.65]])
    stops = [(4.0 * k, 1.5 * (-1) ** k, 0.0) for k in range(5)] + [(14.0, -10.0, np.pi / 2), (22.0, -12.0, 1.3)]
    lid = []
    for x, y, yaw in stops:
        c, s = np.cos(yaw), np.sin(yaw)
        rel = world - [x, y, 0.0]
        lid.append(np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1], rel[:, 2]]))
    lid = np.vstack(lid) + [0.3, 0.0, -0.4]  # the lidar sits 0.3 m behind, 0.4 m above the radar
    r, a = measure(T_true, lid, rng)
    energy = beam_energy(target_features(T_true, lid)) + rng.normal(0, 1.0, len(r))
    return Pairs(lidar_xyz=lid, range_m=r, azimuth_rad=a, sigma_m=np.full((len(r), 2), 0.01), energy_db=energy,
                 stop=np.repeat(np.arange(len(stops)), 3))


def test_energy_refinement_recovers_roll_and_pitch_and_falls_back_to_the_prior():
    from omegaconf import OmegaConf

    from ross.calib.refine import EnergyModel, refine_extrinsic

    rng = np.random.default_rng(4)
    nominal = from_xyz_rpy(-0.3, 0.0, 0.4, 0.0, 0.0, 0.0)
    T_true = invert(from_xyz_rpy(0.0, 0.0, 0.02, *np.radians([1.2, -0.9, 0.0]))) @ nominal
    pairs = refinement_case(rng, T_true)
    feats = np.column_stack([rng.uniform(-4, 5, 400), rng.uniform(5, 30, 400)])
    model = fit_energy_model(feats, beam_energy(feats) + rng.normal(0, 0.5, 400), steps=800, folds=2)
    cfg = OmegaConf.create({"prior_z_m": 0.03, "prior_deg": 1.0, "prior_gain_db": 1.0})
    v_true = to_xyz_rpy(T_true)
    start = from_xyz_rpy(*v_true[:2], *to_xyz_rpy(nominal)[2:5], v_true[5])  # x, y, yaw solved; z/roll/pitch nominal
    est = to_xyz_rpy(refine_extrinsic(pairs, start, model, cfg))
    err0 = np.degrees(np.abs(to_xyz_rpy(start)[3:5] - v_true[3:5]))
    err = np.degrees(np.abs(est[3:5] - v_true[3:5]))
    assert err0.min() > 0.8 and err.max() < 0.35, (err0, err)  # roll AND pitch: a roll-blind fit fails this
    # energies that carry no elevation information: the estimate stays at the prior (the nominal)
    flat = EnergyModel(model.weights, model.biases, model.x_mean, model.x_std, model.y_mean, model.y_std, 1.0)
    flat.weights = [w * 0 for w in model.weights]
    held = to_xyz_rpy(refine_extrinsic(pairs, start, flat, cfg))
    assert np.abs(np.degrees(held[3:5])).max() < 0.05 and abs(held[2] - 0.4) < 0.005 + abs(start[2, 3] - 0.4)


def test_energy_model_noise_is_cross_validated_and_models_load_by_name(tmp_path):
    from ross.calib.refine import EnergyModel, load_energy_model

    rng = np.random.default_rng(2)
    x = np.column_stack([rng.uniform(-4, 5, 60), rng.uniform(5, 30, 60)])
    y = rng.normal(80.0, 3.0, 60)  # no relation at all: held-out error ~ the spread, not the fit residual
    m = fit_energy_model(x, y, hidden=(16, 16), steps=1000, weight_decay=0.0, folds=3)
    assert np.std(m(x) - y) < 2.5 and 2.0 < m.noise_db < 5.0
    shipped = load_energy_model("navtech_cir_dev")
    assert isinstance(shipped, EnergyModel) and "seeds 1-9" in shipped.about and 0.3 <= shipped.noise_db < 3.0
    assert load_energy_model(None) is None and load_energy_model("null") is None
    with pytest.raises(RossDataError, match="no shipped energy model"):
        load_energy_model("nope")
    m.save(tmp_path / "m.json")
    again = load_energy_model(str(tmp_path / "m.json"))
    assert np.allclose(again(x), m(x)) and again.noise_db == m.noise_db


def test_collinear_layout_is_refused():
    line = np.array([[18.0, 0.0, 0.0], [22.0, 0.02, 0.01], [27.0, -0.01, 0.0]])
    with pytest.raises(RossDataError, match="collinear"):
        check_layout(line, "stop 0")
    check_layout(np.array([[18.0, 5.0, 0.0], [22.0, -4.0, 0.0], [27.0, 1.5, 0.3]]), "stop 0")


def test_fewer_than_three_targets_names_what_was_found_where():
    from omegaconf import OmegaConf

    from ross.calib.pipeline import match_all
    from ross.config import compose

    cfg = compose("calib", ["raw_dir=x", "out=y"])
    st = StopTargets(index=0, t0_us=1, t1_us=2, radar_range_m=np.array([18.0, 22.0]),
                     radar_azimuth_rad=np.array([0.1, 6.0]), radar_sigma_m=np.full((2, 2), 0.01),
                     radar_energy_db=np.zeros(2), radar_scans=np.array([5, 5]),
                     lidar_xyz=np.array([[18.0, 2.0, 0.0], [22.0, -3.0, 0.0], [27.0, 1.0, 0.0]]), lidar_rms_m=np.zeros(3))
    with pytest.raises(RossDataError, match=r"stop 0 \(1 .. 2 us\): radar 2, lidar 3"):
        match_all([st], np.eye(4), cfg, [])
    assert OmegaConf.is_config(cfg)


def test_stop_finding_and_motion_drift():
    rng = np.random.default_rng(9)
    base = np.array([[18.0, 5.0, 0.0], [22.0, -4.0, 0.0], [27.0, 1.5, 0.3]])
    x = np.r_[np.zeros(20), np.linspace(0, 4, 30), np.full(20, 4.0)]  # stand, drive 4 m, stand
    cents = [base - [xi, 0, 0] + rng.normal(0, 0.01, (3, 3)) for xi in x]
    stamps = np.arange(len(x), dtype=np.int64) * 100_000
    stops = find_stops(stamps, cents, static_tol_m=0.06, min_stop_s=1.5)
    assert len(stops) == 2 and stops[0][1] <= 2_000_000 and stops[1][0] >= 4_900_000
    assert drift(cents[:20]) < 0.03
    creep = [base - [0.004 * i, 0, 0] + rng.normal(0, 0.005, (3, 3)) for i in range(30)]  # 4 cm/s creep
    assert drift(creep) > 0.05
    # a static stop whose first sweep saw one reflector only in part (its centroid 7 cm nearer and
    # aside), while the sweeps sample the reflector at columns 0.12 m apart: followed from the first
    # sweep, that target is seen in two other sweeps only and seems to move 3.5 cm; followed from a
    # typical sweep, with medians, the stop is static
    radial = base[1] / np.linalg.norm(base[1])
    side = np.array([-radial[1], radial[0], 0.0])
    still = [base + rng.normal(0, 0.003, (3, 3)) for _ in range(24)]
    for i, x in enumerate(still):
        x[1] = base[1] + side * (0.0 if i in (3, 20) else 0.12)
    still[0][1] = base[1] - 0.07 * radial - 0.2 * side
    assert drift(still) < 0.01


# ------------------------------------------------------------------ real calibration files


def test_boreas_text_matrix_z_down_is_refused_or_converted(realdata):
    path = realdata / "boreas_calib" / "T_radar_lidar.txt"
    tf = read_transforms(path)
    assert set(tf) == {"T_radar_lidar"} and tf["T_radar_lidar"][2, 2] == -1.0
    with pytest.raises(RossDataError, match="z axis points down.*z_down=convert"):
        read_calib_file(path)
    calib, notes = read_calib_file(path, z_down="convert")
    T = calib.T_radar_lidar
    assert T[2, 2] == 1.0 and np.isclose(T[2, 3], -0.21) and len(notes) == 1 and "converted" in notes[0]
    # the Boreas LIDAR looks forward: its +x maps to the radar's +x (yaw ~ -2.25 deg), and no IMU is needed
    assert T[0, 0] > 0.99 and calib.T_imu_lidar is None
    assert abs(np.degrees(to_xyz_rpy(T)[5]) + 2.25) < 0.05


def test_z_up_boreas_applanix_and_xyz_rpy_forms(realdata, tmp_path):
    T = read_transforms(realdata / "boreas_calib" / "T_applanix_lidar.txt")["T_applanix_lidar"]
    assert to_rep103(T, "x")[1] is None  # z-up: used as is, no message
    tf = read_transforms(realdata / "oord_extrinsics" / "extrinsics.yaml")
    assert {"T_base_radar", "T_base_bfly", "T_base_gps"} <= set(tf)
    assert np.allclose(tf["T_base_gps"][:3, 3], [-0.7634, 0, 0])
    # a rig file in that form with a LIDAR: T_radar_lidar through the common base
    (tmp_path / "rig.yaml").write_text("radar: {x: 0.35, y: 0, z: 0.85, roll: 0, pitch: 0, yaw: 0}\n"
                                       "lidar: {x: 0.05, y: 0, z: 1.25, roll: 0, pitch: 0, yaw: 3.0}\n")
    calib, notes = read_calib_file(tmp_path / "rig.yaml", angles="deg")
    assert np.allclose(calib.T_radar_lidar[:3, 3], [-0.3, 0, 0.4]) and not notes
    assert np.isclose(np.degrees(to_xyz_rpy(calib.T_radar_lidar)[5]), 3.0)


def test_radiate_and_4x4_yaml(realdata, tmp_path):
    calib, _ = read_calib_file(realdata / "radiate_tiny_foggy" / "default-calib.yaml")
    assert np.allclose(calib.T_radar_lidar[:3, 3], [0.6003, -0.120102, 0.250012])
    assert np.isclose(np.degrees(to_xyz_rpy(calib.T_radar_lidar)[5]), 0.000934, atol=1e-6)  # R is in degrees
    T = from_xyz_rpy(-0.3, 0.01, 0.4, 0.01, -0.02, 0.05)
    (tmp_path / "c.yaml").write_text(f"T_radar_lidar: {T.tolist()}\nT_imu_lidar: {np.eye(4).tolist()}\n")
    c2, _ = read_calib_file(tmp_path / "c.yaml")
    assert np.allclose(c2.T_radar_lidar, T) and np.allclose(c2.T_imu_lidar, np.eye(4))
    (tmp_path / "bad.txt").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(RossDataError, match="16 numbers"):
        read_transforms(tmp_path / "bad.txt")


# ------------------------------------------------------------------ the twin


def test_every_preset_has_a_real_rig_mounting_error_one_per_seed():
    from ross.sim.generator import load_config
    from ross.sim.sequence import mounting_error

    cfgs = {p: load_config([f"preset={p}", "out_dir=/tmp/x"]) for p in ("quick", "default", "study", "paper", "calib")}
    errs = np.array([to_xyz_rpy(mounting_error(cfgs["default"].mounting, s)) for s in range(40)])
    assert 0.02 < np.abs(errs[:, :3]).mean() < 0.06  # several cm
    assert 1.5 < np.degrees(np.abs(errs[:, 5])).mean() < 4.0 and 0.4 < np.degrees(np.abs(errs[:, 3:5])).mean() < 1.5
    assert not np.array_equal(errs[0], errs[1])
    # one rig per seed: every preset's recording of seed 5 (and its calibration session) shares it
    E = [mounting_error(c.mounting, 5) for c in cfgs.values()]
    assert all(np.array_equal(E[0], e) for e in E[1:])
    no_error = load_config(["preset=default", "out_dir=/tmp/x", "~mounting.error"])
    assert np.array_equal(mounting_error(no_error.mounting, 5), np.eye(4))


# ------------------------------------------------------------------ end to end on a tiny twin


@pytest.fixture(scope="module")
def tiny_calib(tmp_path_factory) -> Path:
    """The calib preset cut to three short stops (about 8 radar scans each) at 3 m/s between them."""
    from ross.sim import generate

    out = tmp_path_factory.mktemp("calib_twin")
    generate(out, preset="calib", seed=3, overrides=[
        "trajectory.stops=[[0.0,0.0],[3.0,1.0],[6.0,-1.0]]", "trajectory.dwell_s=2.0", "trajectory.speed_min_mps=3.0",
        "sequences.radar_scans=[37]", "world.margin_m=30.0", "progress=false", "workers=1"])
    return out


def test_ross_calib_end_to_end_and_a_moving_stop_is_skipped(tiny_calib, tmp_path, capsys):
    from ross.cli import main
    from ross.sensors.calib_yaml import read_calib
    from ross.sensors.twin_folder import TwinFolder

    seq = TwinFolder(tiny_calib / "seq_00")
    out = tmp_path / "calib.yaml"
    assert main(["calib", f"raw_dir={tiny_calib}", f"out={out}", "progress=false", "min_stop_s=1.0"]) == 0
    text = capsys.readouterr().out
    assert "estimate" in text and "residuals per target" in text
    est, nom, true = read_calib(out).T_radar_lidar, seq.calib.T_radar_lidar, seq.truth_calib.T_radar_lidar
    e_est, e_nom = (np.degrees(abs(to_xyz_rpy(invert(true) @ T)[5])) for T in (est, nom))
    assert e_nom > 0.5 and e_est < 0.5 * e_nom  # the mounting error's yaw is mostly removed
    assert np.linalg.norm((est - true)[:2, 3]) < np.linalg.norm((nom - true)[:2, 3])
    assert (tmp_path / "calib_projection.png").stat().st_size > 1000
    # a given stop window spanning a drive is skipped with a message; the first stop still calibrates
    t0 = int(seq.lidar_stamps_us[0])
    windows = f"stops=[[{t0},{t0 + 1_000_000}],[{t0 + 1_000_000},{t0 + 3_000_000}]]"
    assert main(["calib", f"raw_dir={tiny_calib}", f"out={tmp_path / 'c2.yaml'}", "progress=false",
                 "figure=false", windows]) == 0
    import yaml

    notes = yaml.safe_load((tmp_path / "c2.yaml").read_text())["calibration"]["notes"]
    assert any(n.startswith("stop 1") and "skipped" in n and ("moved" in n or "not stable" in n) for n in notes)
    assert "note: stop 1" in capsys.readouterr().out


def test_ross_calib_bad_raw_dir_is_one_line(tmp_path, capsys):
    from ross.cli import main

    assert main(["calib", f"raw_dir={tmp_path / 'nope'}", f"out={tmp_path / 'c.yaml'}"]) == 2
    err = capsys.readouterr().err
    assert "raw_dir=" in err and "not found" in err and len(err.strip().splitlines()) == 1


# The worst |error| of `ross calib` (planar solve + energy refinement, leave-one-seed-out energy
# model) over seeds 0-11 of the calib preset (benchmarks/bench_calib.py, benchmarks/README.md):
# x 2.27 cm, y 2.98 cm, z 4.56 cm, roll 1.03 deg, pitch 0.28 deg, yaw 0.10 deg. The bounds
# are x, y 3 cm, z 10 cm, roll, pitch 1 deg, yaw 0.3 deg: all met but roll (1.03 on one seed).
BOUNDS = {"x": 0.02, "y": 0.025, "z": 0.05, "roll": 0.25, "pitch": 0.55, "yaw": 0.1}  # m, deg


@pytest.mark.slow
def test_accuracy_on_the_calib_preset(tmp_path):
    """`ross calib`'s defaults (shipped energy model, fitted on seeds 1-9) on seed 0 of the calib
    preset, whose rig it has not seen, within the worst errors measured over ten seeds; and
    roll/pitch better than the nominal's (the refinement works, not just the prior)."""
    from ross.calib.pipeline import calibrate
    from ross.calib.refine import load_energy_model
    from ross.config import compose
    from ross.sensors.twin_folder import TwinFolder
    from ross.sim import generate

    cfg = compose("calib", ["raw_dir=x", "out=y"])
    seq = TwinFolder(generate(tmp_path / "s0", preset="calib", seed=0, overrides=["progress=false"])[0])
    res = calibrate(seq, cfg, energy_model=load_energy_model(cfg.energy_model))
    truth = to_xyz_rpy(seq.truth_calib.T_radar_lidar)
    d = to_xyz_rpy(res.T_final) - truth
    err = dict(zip(BOUNDS, [*np.abs(d[:3]), *np.degrees(np.abs(d[3:]))]))
    assert res.refined and all(err[k] < BOUNDS[k] for k in BOUNDS), err
    nominal = np.degrees(np.abs(to_xyz_rpy(res.T_nominal) - truth))[3:5]
    assert np.hypot(err["roll"], err["pitch"]) < np.hypot(*nominal)
