"""The HDF5 sequence file: atomic writing and validation against DESIGN §4."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from ross.datasets.h5format import SequenceWriter, validate_sequence_file
from ross.errors import RossDataError


def _age(k: int, size: int) -> np.ndarray:
    """A scan's age (seconds): grows along the rows, NaN on the first row (an unknown age)."""
    age = np.tile(np.arange(size, dtype=np.float64)[:, None] * 0.5 + k, (1, size))
    age[0] = np.nan
    return age


def _write(path: Path, n: int = 3, size: int = 8, truth: bool = True, age: bool = True) -> None:
    with SequenceWriter(path, sequence="s0", size_px=size, resolution_m=0.5, config={"a": 1}, with_truth=truth,
                        with_age=age) as w:
        for k in range(n):
            w.append(radar=np.full((size, size), k, np.uint16), label=np.full((size, size), 3, np.uint8),
                     valid=np.ones((size, size), bool), pose=np.eye(4), timestamp_us=1000 + k,
                     truth=np.full((size, size), 3, np.uint8) if truth else None,
                     age=_age(k, size) if age else None)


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
        (lambda f: (f.__delitem__("age"), f.create_dataset("age", data=np.zeros((3, 8, 4), np.float16))),
         r"/age has per-scan shape \(8, 4\), expected \(8, 8\)"),
        (lambda f: (f.__delitem__("age"), f.create_dataset("age", data=np.zeros((3, 8, 8), np.float32))),
         "/age has dtype float32, expected float16"),
        (lambda f: (f.__delitem__("age"), f.create_dataset("age", data=np.zeros((2, 8, 8), np.float16))),
         "/age has 2 scans"),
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


# ----------------------------------------------------------------------------- /age


def test_age_round_trips_as_float16_with_its_nans(tmp_path: Path) -> None:
    path = tmp_path / "s0.h5"
    _write(path)
    info = validate_sequence_file(path)
    assert info.has_age and info.has_truth
    with h5py.File(path) as f:
        age = f["age"]
        assert age.dtype == np.float16 and age.shape == (3, 8, 8) and age.chunks == (1, 8, 8)
        for k in range(3):
            want = _age(k, 8).astype(np.float16)
            np.testing.assert_array_equal(age[k], want)  # NaN where NaN, every other value equal
            assert np.isnan(age[k][0]).all() and not np.isnan(age[k][1:]).any()
    plain = tmp_path / "plain.h5"
    _write(plain, truth=False, age=False)  # an old-style file: still valid, without the optional datasets
    info = validate_sequence_file(plain)
    assert not info.has_age and not info.has_truth
    with h5py.File(plain) as f:
        assert "age" not in f and "truth" not in f


def _append_one(w: SequenceWriter, size: int = 4, valid: np.ndarray | None = None, **optional) -> None:
    valid = np.ones((size, size), bool) if valid is None else valid
    w.append(radar=np.zeros((size, size)), label=np.zeros((size, size)), valid=valid, pose=np.eye(4),
             timestamp_us=0, **optional)


@pytest.mark.parametrize(
    "with_age, optional, message",
    [
        (True, {}, "with_age=True: pass age"),
        (False, {"age": np.zeros((4, 4))}, "age given, but this writer was opened without with_age"),
        (False, {"truth": np.zeros((4, 4))}, "truth given, but this writer was opened without with_truth"),
        (True, {"age": np.zeros((4, 3))}, r"age: shape \(4, 3\), expected \(4, 4\)"),
        (True, {"age": np.full((4, 4), -0.5)}, "age: negative"),
    ],
)
def test_writer_refuses_a_missing_dropped_or_bad_age(tmp_path: Path, with_age: bool, optional: dict,
                                                    message: str) -> None:
    path = tmp_path / "s0.h5"
    with pytest.raises(ValueError, match=message):
        with SequenceWriter(path, sequence="s0", size_px=4, resolution_m=0.5, with_age=with_age) as w:
            _append_one(w, **optional)
    assert list(tmp_path.iterdir()) == []


def test_age_must_be_nan_where_the_pixel_is_not_valid(tmp_path: Path) -> None:
    valid = np.ones((4, 4), bool)
    valid[1, 2] = False
    age = np.zeros((4, 4))
    with pytest.raises(ValueError, match="age: not NaN at a pixel that is not valid"):
        with SequenceWriter(tmp_path / "s0.h5", sequence="s0", size_px=4, resolution_m=0.5, with_age=True) as w:
            _append_one(w, valid=valid, age=age)
    age[1, 2] = np.nan
    with SequenceWriter(tmp_path / "s0.h5", sequence="s0", size_px=4, resolution_m=0.5, with_age=True) as w:
        _append_one(w, valid=valid, age=age)
    assert validate_sequence_file(tmp_path / "s0.h5").has_age
