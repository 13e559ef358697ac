"""ROS bags: a twin folder → ROS 2 bag (and a ROS 1 bag) → BagReader gives the same data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2

from ross.errors import RossDataError
from ross.sensors.bag_reader import BagReader
from ross.sensors.bag_types import NAVTECH_MSGTYPE, BagTopics, typestore
from ross.sensors.bag_writer import iter_sequence_messages, write_sequence_bag
from ross.sensors.lidar import LidarSweep
from ross.sensors.pointcloud2 import lidar_sweep_to_pointcloud2, pointcloud2_to_array
from ross.sensors.twin_folder import TwinFolder
from test_sensors_io import make_tiny_sequence


@pytest.fixture(scope="module")
def sequence(tmp_path_factory: pytest.TempPathFactory) -> TwinFolder:
    return TwinFolder(make_tiny_sequence(tmp_path_factory.mktemp("seq") / "seq0"))


@pytest.fixture(scope="module")
def bag2(sequence: TwinFolder, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_sequence_bag(sequence, tmp_path_factory.mktemp("bags") / "seq0_bag")


def _assert_same_recording(rec: BagReader, seq: TwinFolder) -> None:
    radar = list(rec.radar_scans())
    assert [s.stamp_us for s in radar] == seq.radar_stamps_us.tolist()
    assert rec.skipped_radar == []
    for got in radar:
        want = seq.read_radar(got.stamp_us)
        assert got.power.dtype == np.uint16
        np.testing.assert_array_equal(got.power, want.power)
        np.testing.assert_array_equal(got.encoder, want.encoder)
        np.testing.assert_array_equal(got.azimuth_rad, want.azimuth_rad)
        np.testing.assert_array_equal(got.azimuth_time_us, want.azimuth_time_us)
        assert (got.resolution_m, got.range_offset_m, got.encoder_size) == (
            want.resolution_m, want.range_offset_m, want.encoder_size)
    lidar = list(rec.lidar_sweeps())
    assert [s.stamp_us for s in lidar] == seq.lidar_stamps_us.tolist()
    for got in lidar:
        want = seq.read_lidar(got.stamp_us)
        np.testing.assert_array_equal(got.points, want.points)
        np.testing.assert_array_equal(got.time_offset_us, want.time_offset_us)
        assert got.time_offset_us.dtype == np.int32
        np.testing.assert_array_equal(got.labels, want.labels)
        np.testing.assert_array_equal(got.ring, want.ring)
    imu, want_imu = rec.imu(), seq.read_imu()
    np.testing.assert_array_equal(imu.t_us, want_imu.t_us)
    np.testing.assert_array_equal(imu.gyro, want_imu.gyro)
    np.testing.assert_array_equal(imu.accel, want_imu.accel)
    assert rec.calib is not None
    assert rec.calib.radar == seq.calib.radar
    np.testing.assert_array_equal(rec.calib.T_radar_lidar, seq.calib.T_radar_lidar)


def test_ros2_bag_roundtrip(sequence: TwinFolder, bag2: Path) -> None:
    assert (bag2 / "metadata.yaml").is_file() and (bag2 / "calib.yaml").is_file()
    assert not list(bag2.parent.glob(".*tmp*"))  # the temporary folder is gone
    rec = BagReader(bag2)
    assert rec.bag_topics == {"/ouster/points": "sensor_msgs/msg/PointCloud2", "/imu/data": "sensor_msgs/msg/Imu",
                              "/navtech/fft_data": NAVTECH_MSGTYPE}
    _assert_same_recording(rec, sequence)


def test_ros2_bag_refuses_overwrite(sequence: TwinFolder, bag2: Path) -> None:
    with pytest.raises(RossDataError, match="already exists"):
        write_sequence_bag(sequence, bag2)


def test_ros1_bag_reads_the_same(sequence: TwinFolder, tmp_path: Path) -> None:
    store = typestore(1)
    bag = tmp_path / "seq0.bag"
    with Writer1(bag) as writer:
        conns = {}
        for topic, msgtype, t_ns, msg in iter_sequence_messages(sequence, store=store):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store)
            writer.write(conns[topic], t_ns, store.serialize_ros1(msg, msgtype))
    (tmp_path / "seq0.calib.yaml").write_text((sequence.path / "calib.yaml").read_text())
    _assert_same_recording(BagReader(bag), sequence)


def test_custom_topics_and_missing_topic_error(sequence: TwinFolder, tmp_path: Path) -> None:
    topics = BagTopics(lidar="/os1/cloud", imu=None, radar="/radar/azimuths")
    bag = write_sequence_bag(sequence, tmp_path / "custom", topics=topics)
    rec = BagReader(bag, topics=topics)
    assert set(rec.bag_topics) == {"/os1/cloud", "/radar/azimuths"}
    assert len(list(rec.radar_scans())) == 3
    with pytest.raises(RossDataError) as err:
        BagReader(bag)  # default topics: the lidar, imu and radar names are not in the bag
    msg = str(err.value)
    assert str(bag) in msg and "/ouster/points" in msg and "/imu/data" in msg and "/navtech/fft_data" in msg
    assert "/os1/cloud" in msg and "/radar/azimuths" in msg  # the topics it has
    with pytest.raises(RossDataError, match="expected sensor_msgs/msg/PointCloud2"):
        BagReader(bag, topics=BagTopics(lidar="/radar/azimuths", imu=None, radar=None))
    with pytest.raises(RossDataError, match="without Navtech fields"):
        BagReader(bag, topics=BagTopics(lidar=None, imu=None, radar="/os1/cloud"))
    with pytest.raises(RossDataError, match="no imu topic configured"):
        rec.imu()
    with pytest.raises(RossDataError, match="bag not found"):
        BagReader(tmp_path / "nope")
    (tmp_path / "junk").mkdir()
    with pytest.raises(RossDataError, match="neither a ROS 2 bag"):
        BagReader(tmp_path / "junk")


def test_radar_needs_bin_size(sequence: TwinFolder, bag2: Path, tmp_path: Path) -> None:
    import shutil

    bare = tmp_path / "bare"
    shutil.copytree(bag2, bare)
    (bare / "calib.yaml").unlink()
    rec = BagReader(bare)
    assert rec.calib is None
    with pytest.raises(RossDataError, match="bin size unknown"):
        next(rec.radar_scans())
    # without calib: encoder size inferred from the angle field, completeness from coverage
    scans = list(BagReader(bare, resolution_m=0.25).radar_scans())
    assert [s.stamp_us for s in scans] == sequence.radar_stamps_us.tolist()
    assert scans[0].encoder_size == 5600


def test_partial_revolutions_are_skipped(sequence: TwinFolder, tmp_path: Path) -> None:
    """A real recording starts and ends mid-turn: only complete revolutions come out."""
    store = typestore(2)
    msgs = [m for m in iter_sequence_messages(sequence, topics=BagTopics(lidar=None, imu=None), store=store)]
    msgs = msgs[25:-10]  # drop the start of the first turn and the end of the last
    bag = tmp_path / "partial"
    with Writer2(bag, version=9) as writer:
        conn = writer.add_connection("/navtech/fft_data", NAVTECH_MSGTYPE, typestore=store)
        for _, msgtype, t_ns, msg in msgs:
            writer.write(conn, t_ns, store.serialize_cdr(msg, msgtype))
    rec = BagReader(bag, topics=BagTopics(lidar=None, imu=None), calib=sequence.calib)
    scans = list(rec.radar_scans())
    assert [s.stamp_us for s in scans] == sequence.radar_stamps_us.tolist()[1:2]
    assert len(rec.skipped_radar) == 2
    rec2 = BagReader(bag, topics=BagTopics(lidar=None, imu=None), resolution_m=0.25)  # no calib: coverage rule
    assert [s.stamp_us for s in rec2.radar_scans()] == sequence.radar_stamps_us.tolist()[1:2]


def _ouster_cloud(store, n_rows: int, n_cols: int, rng: np.random.Generator) -> tuple[object, dict]:
    """A cloud in ouster_ros's 48-byte point layout (ring uint8 in old drivers; no label)."""
    names = ["x", "y", "z", "intensity", "t", "reflectivity", "ring", "ambient", "range"]
    offsets = [0, 4, 8, 16, 20, 24, 26, 28, 32]
    codes = [7, 7, 7, 7, 6, 4, 2, 4, 6]
    formats = ["<f4", "<f4", "<f4", "<f4", "<u4", "<u2", "u1", "<u2", "<u4"]
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 48})
    n = n_rows * n_cols
    arr = np.zeros(n, dtype)
    for name in ("x", "y", "z", "intensity"):
        arr[name] = rng.normal(size=n)
    arr["t"] = np.tile(np.arange(n_cols, dtype=np.uint32) * 97_656, n_rows)  # ns
    arr["ring"] = np.repeat(np.arange(n_rows), n_cols)
    arr["reflectivity"] = 7
    row_step = 48 * n_cols + 16  # padded rows
    data = np.zeros((n_rows, row_step), np.uint8)
    data[:, : 48 * n_cols] = np.frombuffer(arr.tobytes(), np.uint8).reshape(n_rows, -1)
    PF = store.types["sensor_msgs/msg/PointField"]
    Time = store.types["builtin_interfaces/msg/Time"]
    msg = store.types["sensor_msgs/msg/PointCloud2"](
        header=store.types["std_msgs/msg/Header"](stamp=Time(sec=1_700_000_000, nanosec=123_456_789), frame_id="os"),
        height=n_rows, width=n_cols,
        fields=[PF(name=a, offset=o, datatype=c, count=1) for a, o, c in zip(names, offsets, codes)],
        is_bigendian=False, point_step=48, row_step=row_step, data=data.ravel(), is_dense=True)
    return msg, {"arr": arr}


def test_plain_ouster_cloud_without_label(tmp_path: Path) -> None:
    store = typestore(2)
    rng = np.random.default_rng(5)
    msg, ref = _ouster_cloud(store, 8, 32, rng)
    arr = pointcloud2_to_array(msg)
    assert arr.shape == (256,)
    np.testing.assert_array_equal(arr["x"], ref["arr"]["x"])
    np.testing.assert_array_equal(arr["reflectivity"], 7)
    bag = tmp_path / "ouster"
    with Writer2(bag, version=9) as writer:
        conn = writer.add_connection("/ouster/points", "sensor_msgs/msg/PointCloud2", typestore=store)
        writer.write(conn, 1, store.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))
    (scan,) = BagReader(bag, topics=BagTopics(imu=None, radar=None)).lidar_sweeps()
    assert scan.stamp_us == 1_700_000_000_123_456 and scan.labels is None
    np.testing.assert_array_equal(scan.points[:, 0], ref["arr"]["x"])
    np.testing.assert_array_equal(scan.points[:, 3], ref["arr"]["intensity"])
    np.testing.assert_array_equal(scan.ring, np.repeat(np.arange(8), 32))
    np.testing.assert_array_equal(scan.time_offset_us, np.round(np.tile(np.arange(32) * 97.656, 8)).astype(np.int32))


def test_pointcloud2_roundtrip_and_bad_fields() -> None:
    store = typestore(2)
    rng = np.random.default_rng(6)
    n = 4 * 16
    scan = LidarSweep(stamp_us=1_700_000_000_000_001, points=rng.normal(size=(n, 4)).astype(np.float32),
                     time_offset_us=np.arange(n, dtype=np.int32) * 1000, labels=np.full(n, 19, np.uint16),
                     ring=(np.arange(n) // 16).astype(np.uint16))
    msg = lidar_sweep_to_pointcloud2(store, scan, columns=16)
    assert (msg.height, msg.width, msg.point_step) == (4, 16, 28)
    arr = pointcloud2_to_array(msg)
    assert set(arr.dtype.names) == {"x", "y", "z", "intensity", "t", "ring", "label"}
    np.testing.assert_array_equal(arr["t"], np.arange(n) * 1_000_000)
    msg.fields[0].datatype = 42
    with pytest.raises(RossDataError, match="unknown PointField datatype 42"):
        pointcloud2_to_array(msg)
    msg.fields[0].datatype = 7
    msg.data = msg.data[:100]
    with pytest.raises(RossDataError, match="fewer than 64 points"):
        pointcloud2_to_array(msg)
    with pytest.raises(RossDataError, match="offsets must lie"):
        lidar_sweep_to_pointcloud2(store, LidarSweep(stamp_us=0, points=scan.points,
                                                   time_offset_us=-scan.time_offset_us - 1))
