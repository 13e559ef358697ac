"""Odometry inputs (issue 12, item 3): FAST-LIO2's nav_msgs/Odometry topic in ROS 1 and ROS 2 bags,
TUM and KITTI files, each with the frame it refers to (lidar, IMU/body, radar) and its extrinsic,
scored (ATE/RPE) against the twin's truth like every other odometry."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from scipy.spatial.transform import Rotation

from ross.cli import main as ross_main
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.fileio import read_yaml, write_yaml
from ross.geometry import from_xyz_rpy, invert
from ross.sensors.bag_reader import BagReader
from ross.sensors.bag_types import BagTopics, header, typestore
from ross.sensors.bag_writer import iter_sequence_messages
from ross.sensors.poses import read_stamped_poses, write_kitti_poses, write_tum_poses

T_IMU_LIDAR = from_xyz_rpy(0.12, -0.05, -0.8, 0.02, -0.01, 0.3)  # an IMU below the lidar, turned 17 degrees


@pytest.fixture(scope="module")
def raw(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A synthetic twin recording whose calib.yaml has a real T_imu_lidar."""
    root = tmp_path_factory.mktemp("raw")
    seq = write_synthetic_sequence(root / "s", radar_scans=4, points_per_sweep=2000)
    calib = read_yaml(seq / "calib.yaml")
    calib["T_imu_lidar"] = T_IMU_LIDAR.tolist()
    write_yaml(seq / "calib.yaml", calib)
    return root


def fastlio_poses(raw: Path, noise_m: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """What FAST-LIO2 would publish at 20 Hz: ``T_camera_init_body``, body = the IMU, world = the
    IMU at the first pose, with centimetre noise."""
    t, T_wl = read_stamped_poses(raw / "s" / "truth" / "poses_lidar.txt")
    keep = np.arange(0, len(t), 10)
    T_wb = T_wl[keep] @ invert(T_IMU_LIDAR)
    T = invert(T_wb[0]) @ T_wb
    T[:, :3, 3] += np.random.default_rng(0).normal(0, noise_m, (len(keep), 3))
    return t[keep], T


def odometry_messages(store, t_us: np.ndarray, poses: np.ndarray, topic: str = "/Odometry"):
    """``(topic, msgtype, t_ns, msg)`` of nav_msgs/Odometry messages (frame camera_init, child body)."""
    ty = store.types
    zeros = np.zeros(36)
    for t, T in zip(t_us.tolist(), poses):
        q = Rotation.from_matrix(T[:3, :3]).as_quat()
        pose = ty["geometry_msgs/msg/Pose"](position=ty["geometry_msgs/msg/Point"](x=T[0, 3], y=T[1, 3], z=T[2, 3]),
                                             orientation=ty["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2],
                                                                                            w=q[3]))
        vec = ty["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        twist = ty["geometry_msgs/msg/TwistWithCovariance"](twist=ty["geometry_msgs/msg/Twist"](linear=vec, angular=vec),
                                                             covariance=zeros)
        msg = ty["nav_msgs/msg/Odometry"](header=header(store, t * 1000, "camera_init"), child_frame_id="body",
                                          pose=ty["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=zeros),
                                          twist=twist)
        yield topic, "nav_msgs/msg/Odometry", t * 1000, msg


def write_bag(path: Path, ros: int, messages) -> Path:
    """A ROS 1 ``.bag`` or ROS 2 bag folder of ``messages`` (``(topic, msgtype, t_ns, msg)``, time order)."""
    store = typestore(ros)
    conns: dict[str, object] = {}
    writer = Writer1(path) if ros == 1 else Writer2(path, version=9)
    with writer:
        for topic, msgtype, t_ns, msg in messages:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            data = store.serialize_ros1(msg, msgtype) if ros == 1 else store.serialize_cdr(msg, msgtype)
            writer.write(conns[topic], t_ns, data)
    return path


def _labels(raw: Path, out: Path, capsys, *odometry: str) -> tuple[list[str], dict]:
    assert ross_main(["labels", "source=twin", f"raw_dir={raw}", f"out_dir={out}", "progress=false", "workers=1",
                      *odometry]) == 0
    lines = capsys.readouterr().out.splitlines()
    return lines, json.loads((out / "labels_report.json").read_text())["sequences"]["s"]["odometry"]


@pytest.mark.parametrize("ros", [1, 2])
def test_fastlio_odometry_topic_in_a_bag(raw: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], ros: int) -> None:
    t, T = fastlio_poses(raw)
    bag = write_bag(tmp_path / ("fastlio.bag" if ros == 1 else "fastlio"), ros, odometry_messages(typestore(ros), t, T))
    track = BagReader(bag, topics=BagTopics(lidar=None, imu=None, radar=None)).odometry("/Odometry")
    np.testing.assert_allclose(track.poses, T, atol=1e-9)
    assert (track.frame_id, track.child_frame_id) == ("camera_init", "body")
    lines, errors = _labels(raw, tmp_path / "h5", capsys, "odometry=odometry_topic", f"odometry.bag={bag}")
    assert (f"ross labels: s: read {len(t)} odometry poses: /Odometry of {bag} (nav_msgs/Odometry, camera_init -> "
            "body) as T_world_body; T_imu_lidar from calib.yaml") in lines
    assert errors["ate_m"] < 0.03 and errors["poses"] >= len(t) - 2  # centimetre noise, the extrinsic applied
    want = (f"ross labels: s: odometry odometry_topic against the truth: ATE {errors['ate_m']:.3f} m, RPE "
            f"{errors['rpe_trans_m']:.3f} m / {errors['rpe_rot_deg']:.2f} deg per {errors['rpe_delta_s']:.1f} s "
            f"({errors['poses']} poses over {errors['length_m']:.1f} m)")
    assert want in lines
    # the same poses taken for the lidar's: the 17 degree extrinsic turns the drive, and ATE shows it
    _, wrong = _labels(raw, tmp_path / "h5_wrong", capsys, "odometry=odometry_topic", f"odometry.bag={bag}",
                       "odometry.frame=lidar")
    assert wrong["ate_m"] > 0.2 > 5 * errors["ate_m"]


def test_tum_and_kitti_files_in_the_imu_frame(raw: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t, T = fastlio_poses(raw)
    write_tum_poses(tmp_path / "fastlio_tum.txt", t, T)
    lines, tum = _labels(raw, tmp_path / "h5_tum", capsys, "odometry=poses_file", f"odometry.path={tmp_path}/fastlio_tum.txt",
                         "odometry.format=tum", "odometry.frame=imu")
    assert tum["ate_m"] < 0.03
    assert (f"ross labels: s: read {len(t)} odometry poses: {tmp_path}/fastlio_tum.txt (tum) as T_world_imu; "
            "T_imu_lidar from calib.yaml") in lines
    write_kitti_poses(tmp_path / "poses.txt", T)
    np.savetxt(tmp_path / "times.txt", t / 1e6, fmt="%.6f")
    lines, kitti = _labels(raw, tmp_path / "h5_kitti", capsys, "odometry=poses_file", f"odometry.path={tmp_path}/poses.txt",
                           f"odometry.times={tmp_path}/times.txt", "odometry.frame=body",
                           f"odometry.extrinsic={T_IMU_LIDAR.round(12).tolist()}")
    assert kitti["ate_m"] == pytest.approx(tum["ate_m"], abs=2e-3)
    assert (f"ross labels: s: read {len(t)} odometry poses: {tmp_path}/poses.txt (kitti) as T_world_body; "
            "T_body_lidar from odometry.extrinsic") in lines


def test_odometry_topic_of_the_recordings_own_bag(raw: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """source=rosbag: FAST-LIO2 recorded beside the sensors, in the same bag."""
    import heapq

    store = typestore(2)
    t, T = fastlio_poses(raw)
    sensors = iter_sequence_messages(raw / "s", topics=BagTopics(imu=None), store=store)
    merged = heapq.merge(sensors, odometry_messages(store, t, T), key=lambda m: m[2])
    bags = tmp_path / "bags"
    bags.mkdir()
    write_bag(bags / "s", 2, merged)
    shutil.copy(raw / "s" / "calib.yaml", bags / "s" / "calib.yaml")
    assert ross_main(["labels", "source=rosbag", f"raw_dir={bags}", f"out_dir={tmp_path / 'h5'}", "progress=false",
                      "workers=1", "source.topics.imu=null", "odometry=odometry_topic", "grid.size_px=64",
                      "grid.resolution_m=0.5"]) == 0
    out = capsys.readouterr().out
    assert f"read {len(t)} odometry poses: /Odometry of {bags / 's'} (nav_msgs/Odometry, camera_init -> body)" in out
    assert (tmp_path / "h5" / "s.h5").is_file()


def test_odometry_input_errors(raw: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    t, T = fastlio_poses(raw)
    bag = write_bag(tmp_path / "b", 2, odometry_messages(typestore(2), t, T, topic="/fast_lio/odom"))
    base = ["labels", "source=twin", f"raw_dir={raw}", f"out_dir={tmp_path / 'h5'}", "progress=false", "workers=1"]
    assert ross_main([*base, "odometry=odometry_topic", f"odometry.bag={bag}"]) == 2
    assert capsys.readouterr().err.strip() == (
        f"ross labels: error: {bag}: bag has no odometry topic /Odometry; topics in the bag: /fast_lio/odom "
        "(nav_msgs/msg/Odometry)")
    assert ross_main([*base, "odometry=odometry_topic"]) == 2
    assert capsys.readouterr().err.strip() == (
        "ross labels: error: sequence s: odometry=odometry_topic needs odometry.bag=<bag path, {raw_dir}/{sequence} "
        "placeholders> (the recording is not a bag)")
    bare = tmp_path / "bare"
    shutil.copytree(raw, bare)
    calib = read_yaml(bare / "s" / "calib.yaml")
    del calib["T_imu_lidar"]
    write_yaml(bare / "s" / "calib.yaml", calib)
    assert ross_main([*base[:2], f"raw_dir={bare}", *base[3:], "odometry=odometry_topic", f"odometry.bag={bag}",
                      "odometry.topic=/fast_lio/odom"]) == 2
    assert capsys.readouterr().err.strip() == (
        "ross labels: error: sequence s: odometry.frame=body needs T_imu_lidar in the calib.yaml or "
        "odometry.extrinsic=<4x4 T_body_lidar or a calibration file>")
    assert ross_main([*base, "odometry=odometry_topic", f"odometry.bag={bag}", "odometry.topic=/fast_lio/odom",
                      "odometry.frame=base_link"]) == 2
    assert "odometry.frame='base_link'; expected lidar, imu, body, radar" in capsys.readouterr().err
