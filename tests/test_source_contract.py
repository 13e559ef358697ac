"""Every registered recording source keeps the Source / Recording contract, and `ross labels` runs on it.

For each kind of :func:`ross.datasets.sources.available_sources` a tiny raw folder in that
format is built (:data:`TINY`, from the synthetic recording; a registered source without a
builder fails :func:`test_every_registered_source_has_a_tiny_recording`), opened through the
registry and checked by :func:`check_source`; label generation then writes one HDF5 file per
sequence. :func:`test_the_contract_catches_broken_sources` runs the same checks on sources that
are wrong in one way each, so a check that stops checking fails too.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

from ross.config import CONF_DIR
from ross.datasets.h5format import validate_sequence_file
from ross.datasets.labelgen.runner import generate_labels
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.datasets.sources import available_sources, make_source, source_class
from ross.datasets.sources.base import COMMON_KEYS, Recording, Source
from ross.datasets.sources.twin import TwinRecording, TwinSource
from ross.errors import RossConfigError, RossDataError
from ross.sensors.calib_yaml import Calib
from ross.sensors.lidar import LidarSweep
from ross.sensors.navtech import PolarScan
from labelgen_fixtures import labels_config

SEQUENCES = ["seq_a", "seq_b"]
GRID = {"size_px": 64, "resolution_m": 0.5}  # sources without truth: the synthetic truth grid


@dataclass
class Tiny:
    """A tiny raw folder of one format: what to open, which labels config runs on it, and a file
    of the recording whose change must change the fingerprint."""

    raw_dir: Path
    options: dict  # the source options (the rest of the `source` node)
    labels: dict  # the label-generation keys the format needs (grid, odometry)
    changed: Callable[[Path], Path]  # (raw_dir / sequence) -> a file of it


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("synthetic")
    for seed, name in enumerate(SEQUENCES):
        write_synthetic_sequence(root / name, radar_scans=3, points_per_sweep=4000, seed=seed)
    return root


def _poses_files(synthetic: Path, dst: Path) -> dict:
    """The sequences' true lidar trajectories as stamped files: odometry=poses_file."""
    dst.mkdir(parents=True)
    for name in SEQUENCES:
        shutil.copy(synthetic / name / "truth" / "poses_lidar.txt", dst / f"{name}.txt")
    return {"kind": "poses_file", "path": f"{dst}/{{sequence}}.txt", "format": "stamped", "frame": "lidar"}


def tiny_twin(synthetic: Path, dst: Path) -> Tiny:
    shutil.copytree(synthetic, dst / "raw")
    # a twin folder is immutable once meta.yaml is written: its fingerprint covers meta + calib
    return Tiny(dst / "raw", {}, {}, lambda seq: seq / "calib.yaml")


def tiny_rosbag(synthetic: Path, dst: Path) -> Tiny:
    from ross.sensors.bag_writer import write_sequence_bag

    for name in SEQUENCES:
        write_sequence_bag(synthetic / name, dst / "raw" / name)
    (dst / "raw" / "not_a_bag.txt").write_text("ignored")

    def data_file(bag: Path) -> Path:
        return max((p for p in bag.iterdir() if p.suffix not in (".yaml",)), key=lambda p: p.stat().st_size)

    return Tiny(dst / "raw", {"topics": {"imu": None}}, {"grid": GRID, "odometry": _poses_files(synthetic, dst / "poses")},
                data_file)


def tiny_folder(synthetic: Path, dst: Path) -> Tiny:
    for name in SEQUENCES:
        src, seq = synthetic / name, dst / "raw" / name
        shutil.copytree(src / "radar", seq / "radar")
        shutil.copytree(src / "lidar", seq / "lidar")
        shutil.copytree(src / "lidar_labels", seq / "labels")
        shutil.copy(src / "calib.yaml", seq / "calib.yaml")
    (dst / "raw" / "notes").mkdir()  # not a sequence: no radar/ and lidar/
    return Tiny(dst / "raw", {}, {"grid": GRID, "odometry": _poses_files(synthetic, dst / "poses")},
                lambda seq: sorted((seq / "radar").iterdir())[1])


#: source kind -> builder of a tiny raw folder in its format (a new source adds one line here)
TINY: dict[str, Callable[[Path, Path], Tiny]] = {"twin": tiny_twin, "rosbag": tiny_rosbag, "folder": tiny_folder}


# ----------------------------------------------------------------------------- the contract


def check_source(make: Callable[[], Source], tiny: Tiny) -> None:
    """Assert the Source / Recording contract of the sources ``make()`` builds over ``tiny``."""
    source = make()
    names = source.sequences()
    assert names == sorted(set(names)), f"sequences() not sorted and unique: {names}"
    assert names == SEQUENCES, f"sequences() = {names}, expected {SEQUENCES}"
    with pytest.raises(RossDataError):
        source.open("no_such_sequence")
    for name in names:
        rec = source.open(name)
        assert isinstance(rec, Recording), type(rec)
        assert rec.name == name, f"open({name!r}).name = {rec.name!r}"
        check_recording(rec)
        check_fingerprint(make, name, tiny.changed(tiny.raw_dir / name))


def check_recording(rec: Recording) -> None:
    assert isinstance(rec.calib, Calib) and rec.calib.T_radar_lidar.shape == (4, 4), "calib"
    assert rec.truth_calib is None or isinstance(rec.truth_calib, Calib), "truth_calib"

    scans = list(rec.radar_scans())
    assert scans, "no radar scans"
    assert [s.stamp_us for s in rec.radar_scans()] == [s.stamp_us for s in scans], "radar_scans() not re-iterable"
    last_t = None
    for scan in scans:
        assert isinstance(scan, PolarScan), type(scan)
        t = np.asarray(scan.azimuth_time_us)
        a = scan.num_azimuths
        assert scan.power.shape[0] == a and scan.azimuth_rad.shape == (a,) and t.shape == (a,), "scan shapes"
        assert np.issubdtype(t.dtype, np.integer), f"azimuth_time_us dtype {t.dtype}"
        assert np.all(np.diff(t) >= 0) and t[-1] > t[0], "azimuth times: per azimuth, increasing within the scan"
        assert last_t is None or t[0] >= last_t, "radar scans overlap or are not in time order"
        last_t = int(t[-1])
        assert scan.resolution_m > 0, "resolution_m"
    stamps = [s.stamp_us for s in scans]
    assert all(b > a for a, b in zip(stamps, stamps[1:])), f"radar stamps not increasing: {stamps}"
    n = rec.num_radar_scans()
    assert n is None or n == len(scans), f"num_radar_scans() = {n}, iterated {len(scans)}"

    sweeps = list(rec.lidar_sweeps())
    assert sweeps, "no lidar sweeps"
    for sweep in sweeps:
        assert isinstance(sweep, LidarSweep), type(sweep)
        k = len(sweep.points)
        assert sweep.points.shape == (k, 4) and sweep.points.dtype == np.float32, "points (N, 4) float32"
        assert sweep.time_offset_us.shape == (k,) and int(sweep.time_offset_us.min()) >= 0, \
            "per-point offsets (N,) >= 0 from the sweep start"
        assert sweep.labels is None or sweep.labels.shape == (k,), "labels (N,)"
    starts = [s.stamp_us for s in sweeps]
    assert all(b > a for a, b in zip(starts, starts[1:])), "lidar sweeps not in time order"
    n = rec.num_lidar_sweeps()
    assert n is None or n == len(sweeps), f"num_lidar_sweeps() = {n}, iterated {len(sweeps)}"

    grid = rec.truth_grid
    assert rec.has_truth == (grid is not None), "has_truth"
    label = rec.truth_label(scans[0])
    if grid is None:
        assert label is None, "truth_label without a truth_grid"
    else:
        size, res = grid
        assert isinstance(size, int) and size > 0 and res > 0, f"truth_grid {grid}"
        assert label is not None and label.shape == (size, size) and label.dtype == np.uint8, "truth_label shape"
    poses = rec.truth_poses("radar")
    if poses is not None:
        t, T = poses
        assert T.shape == (len(t), 4, 4) and np.all(np.diff(t) > 0), "truth_poses: (N,) increasing, (N, 4, 4)"


def check_fingerprint(make: Callable[[], Source], name: str, changed: Path) -> None:
    first, again = make().open(name).fingerprint(), make().open(name).fingerprint()
    assert isinstance(first, str) and first, "fingerprint"
    assert first == again, "fingerprint not stable across two opens"
    st = changed.stat()
    os.utime(changed, ns=(st.st_atime_ns, st.st_mtime_ns + 2_000_000_000))  # the file is rewritten
    assert make().open(name).fingerprint() != first, f"fingerprint did not change with {changed.name}"


# ----------------------------------------------------------------------------- every registered source


def test_every_registered_source_has_a_tiny_recording_and_a_config():
    kinds = available_sources()
    assert set(kinds) >= {"twin", "rosbag", "folder"}
    missing = sorted(set(kinds) - set(TINY))
    assert not missing, f"add a tiny-recording builder for {missing} to TINY in {__file__}"
    files = sorted(p.stem for p in (CONF_DIR / "labels" / "source").glob("*.yaml"))
    assert files == kinds, f"conf/labels/source/ has {files}, the registry {kinds}"


@pytest.mark.parametrize("kind", available_sources())
def test_config_file_keys_are_the_options(kind, tmp_path):
    node = yaml.safe_load((CONF_DIR / "labels" / "source" / f"{kind}.yaml").read_text())
    assert node["kind"] == kind
    fields = {f.name for f in dataclasses.fields(source_class(kind).Options)}
    assert set(node) - set(COMMON_KEYS) == fields, f"conf/labels/source/{kind}.yaml keys vs {kind} Options"
    options = {k: v for k, v in node.items() if k != "kind"}
    make_source(kind, tmp_path, **options)  # the file's values have the options' types


@pytest.mark.parametrize("kind", available_sources())
def test_typos_and_wrong_types_are_rejected(kind, tmp_path):
    fields = [f.name for f in dataclasses.fields(source_class(kind).Options)]
    for key in fields or ["extrinsics"]:
        typo = key[:-1]
        with pytest.raises(RossConfigError, match=rf"source\.{typo}: unknown option; did you mean source\.{key}\?"):
            make_source(kind, tmp_path, **{typo: None})
    for key in fields:
        with pytest.raises(RossConfigError, match=rf"source\.{key}=<object"):
            make_source(kind, tmp_path, **{key: object()})
    with pytest.raises(RossConfigError, match=rf"did you mean source.kind={kind}\?"):
        make_source(kind + "x", tmp_path)


@pytest.mark.parametrize("kind", available_sources())
def test_source_keeps_the_contract_and_labels_come_out(kind, synthetic, tmp_path):
    if kind not in TINY:
        pytest.fail(f"no tiny recording for source {kind!r} (see TINY)")
    tiny = TINY[kind](synthetic, tmp_path)
    check_source(lambda: make_source(kind, tiny.raw_dir, **tiny.options), tiny)

    cfg = labels_config(tiny.raw_dir, tmp_path / "h5", report={"enabled": False}, source={"kind": kind, **tiny.options},
                        **tiny.labels)
    out, summary = generate_labels(cfg)
    assert summary["built"] == SEQUENCES
    source = make_source(kind, tiny.raw_dir, **tiny.options)
    for name in SEQUENCES:
        info = validate_sequence_file(out / f"{name}.h5")
        # the tiny recordings' trajectories cover every scan: each one is labelled
        assert info.num_scans == len(list(source.open(name).radar_scans())) == 3
        assert info.has_truth == source.open(name).has_truth


def test_a_source_option_typo_stops_label_generation(synthetic, tmp_path):
    raw = tiny_folder(synthetic, tmp_path).raw_dir
    cfg = labels_config(raw, tmp_path / "h5", source={"kind": "folder", "time_from_azimut": "cw"}, grid=GRID)
    with pytest.raises(RossConfigError, match=r"source\.time_from_azimut: unknown option; did you mean "
                                              r"source\.time_from_azimuth\?"):
        generate_labels(cfg)
    assert not (tmp_path / "h5").exists()


# ----------------------------------------------------------------------------- the checks catch broken sources


class _Rec(TwinRecording):
    pass


class _ReversedScans(_Rec):
    def radar_scans(self) -> Iterator[PolarScan]:
        return iter(list(super().radar_scans())[::-1])


class _OneShotScans(_Rec):
    def __init__(self, path) -> None:
        super().__init__(path)
        self._scans = super().radar_scans()

    def radar_scans(self) -> Iterator[PolarScan]:
        return self._scans


class _ScanStampForEveryAzimuth(_Rec):
    def radar_scans(self) -> Iterator[PolarScan]:
        for s in super().radar_scans():
            yield dataclasses.replace(s, azimuth_time_us=np.full_like(s.azimuth_time_us, s.stamp_us))


class _WrongCount(_Rec):
    def num_radar_scans(self) -> int:
        return super().num_radar_scans() + 1


class _CentredSweepTimes(_Rec):
    def lidar_sweeps(self) -> Iterator[LidarSweep]:
        for s in super().lidar_sweeps():
            mid = int(np.median(s.time_offset_us))
            yield dataclasses.replace(s, stamp_us=s.stamp_us + mid, time_offset_us=s.time_offset_us - mid)


class _PathFingerprint(_Rec):
    def fingerprint(self) -> str:
        return hashlib.sha1(str(self.folder.path).encode()).hexdigest()[:16]


class _RandomFingerprint(_Rec):
    def fingerprint(self) -> str:
        return uuid.uuid4().hex[:16]


class _CroppedTruth(_Rec):
    def truth_label(self, scan: PolarScan) -> np.ndarray | None:
        return super().truth_label(scan)[:-1]


class _WrongName(_Rec):
    def __init__(self, path) -> None:
        super().__init__(path)
        self.name = f"{self.name}.seq"


MUTANTS = {
    "reversed radar scans": (_ReversedScans, "radar scans overlap or are not in time order"),
    "one-shot radar iterator": (_OneShotScans, "not re-iterable"),
    "no per-azimuth times": (_ScanStampForEveryAzimuth, "azimuth times: per azimuth"),
    "wrong num_radar_scans": (_WrongCount, "num_radar_scans"),
    "negative point offsets": (_CentredSweepTimes, "offsets"),
    "fingerprint of the path": (_PathFingerprint, "fingerprint did not change"),
    "random fingerprint": (_RandomFingerprint, "not stable"),
    "truth label of the wrong shape": (_CroppedTruth, "truth_label shape"),
    "name not the sequence's": (_WrongName, "open"),
    "unsorted sequences": (None, "not sorted"),
}


@pytest.mark.parametrize("mutant", list(MUTANTS))
def test_the_contract_catches_broken_sources(mutant, synthetic, tmp_path):
    rec_cls, message = MUTANTS[mutant]
    tiny = tiny_twin(synthetic, tmp_path)

    class Broken(TwinSource):
        def open(self, name: str) -> TwinRecording:
            return rec_cls(self.raw_dir / name) if rec_cls else super().open(name)

        def sequences(self) -> list[str]:
            return super().sequences()[::-1] if rec_cls is None else super().sequences()

    with pytest.raises(AssertionError, match=message):
        check_source(lambda: Broken(tiny.raw_dir), tiny)


def test_nested_options_are_checked_too(tmp_path):
    with pytest.raises(RossConfigError, match=r"source\.topics\.lidr: unknown option; did you mean source\.topics\.lidar\?"):
        make_source("rosbag", tmp_path, topics={"lidr": "/os1/points"})
    with pytest.raises(RossConfigError, match=r"source\.topics\.radar=3: expected str or null"):
        make_source("rosbag", tmp_path, topics={"radar": 3})
    partial = make_source("rosbag", tmp_path, topics={"lidar": "/os1/points"}).options.topics
    assert (partial.lidar, partial.imu, partial.radar) == ("/os1/points", "/imu/data", "/navtech/fft_data")
