"""The HDF5 sequence file: atomic writing and validation against DESIGN §4."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from ross.datasets.h5format import SequenceWriter, validate_sequence_file
from ross.errors import RossDataError


def _write(path: Path, n: int = 3, size: int = 8, truth: bool = True) -> None:
    with SequenceWriter(path, sequence="s0", size_px=size, resolution_m=0.5, config={"a": 1}, with_truth=truth) as w:
        for k in range(n):
            w.append(radar=np.full((size, size), k, np.uint16), label=np.full((size, size), 3, np.uint8),
                     valid=np.ones((size, size), bool), pose=np.eye(4), timestamp_us=1000 + k,
                     truth=np.full((size, size), 3, np.uint8) if truth else None)


def test_writer_produces_a_valid_file(tmp_path: Path) -> None:
    path = tmp_path / "s0.h5"
    _write(path)
    info = validate_sequence_file(path)
    assert (info.num_scans, info.size_px, info.sequence, info.has_truth) == (3, 8, "s0", True)
    assert info.config == {"a": 1}
    with h5py.File(path) as f:
        assert f["radar"].chunks == (1, 8, 8)
        assert f["timestamp"][:].tolist() == [1000, 1001, 1002]
        assert f.attrs["format"] == "ross-radarseg"
    assert not list(tmp_path.glob(".*tmp"))


def test_failed_write_leaves_nothing(tmp_path: Path) -> None:
    path = tmp_path / "s0.h5"
    with pytest.raises(RuntimeError):
        with SequenceWriter(path, sequence="s0", size_px=4, resolution_m=0.5) as w:
            w.append(radar=np.zeros((4, 4)), label=np.zeros((4, 4)), valid=np.zeros((4, 4)), pose=np.eye(4), timestamp_us=0)
            raise RuntimeError("killed")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda f: f.__delitem__("valid"), "missing dataset /valid"),
        (lambda f: (f.__delitem__("label"), f.create_dataset("label", data=np.zeros((3, 8, 8), np.int32))), "/label has dtype"),
        (lambda f: (f.__delitem__("pose"), f.create_dataset("pose", data=np.zeros((3, 3, 3)))), "/pose has per-scan shape"),
        (lambda f: (f.__delitem__("timestamp"), f.create_dataset("timestamp", data=np.zeros(2, np.int64))), "/timestamp has 2 scans"),
        (lambda f: f.attrs.__setitem__("format", "other"), "format="),
    ],
)
def test_validation_names_the_problem(tmp_path: Path, damage, message: str) -> None:
    path = tmp_path / "s0.h5"
    _write(path)
    with h5py.File(path, "a") as f:
        damage(f)
    with pytest.raises(RossDataError, match=message) as err:
        validate_sequence_file(path)
    assert str(path) in str(err.value)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(RossDataError, match="not found"):
        validate_sequence_file(tmp_path / "nope.h5")
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    with pytest.raises(RossDataError, match="not a readable HDF5"):
        validate_sequence_file(bad)
