"""Strict readers: a ``.bin`` is checked to the byte, zero-padded names are found, and a file where a
folder is wanted is one clear line, never a traceback (issue 12, item 6)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from ross.cli import main as ross_main
from ross.datasets.labelgen.synthetic import write_synthetic_sequence
from ross.datasets.sources.folder import FolderRecording
from ross.errors import RossDataError
from ross.fileio import make_dir, require_dir, stamped_files
from ross.sensors import lidar as lidar_io


@pytest.mark.parametrize("extra", [1, 2, 3, 8, 15])
def test_bin_size_is_checked_exactly(tmp_path: Path, extra: int) -> None:
    path = tmp_path / "a.bin"
    path.write_bytes(np.zeros(5 * 16 + extra, np.uint8).tobytes())  # 1-3 bytes over used to read as 5 points
    with pytest.raises(RossDataError) as e:
        lidar_io.read_bin(path)
    assert str(e.value) == (f"{path}: size {80 + extra} bytes is not a multiple of 16 (float32 x, y, z, intensity "
                            f"per point; 5 points and {extra} bytes over)")


def test_bin_of_exact_size_reads_every_point(tmp_path: Path) -> None:
    pts = np.arange(7 * 4, dtype=np.float32).reshape(7, 4)
    lidar_io.write_bin(tmp_path / "a.bin", pts)
    np.testing.assert_array_equal(lidar_io.read_bin(tmp_path / "a.bin"), pts)


def test_label_count_error_names_both_files(tmp_path: Path) -> None:
    lidar_io.write_bin(tmp_path / "a.bin", np.zeros((6, 4), np.float32))
    lidar_io.write_label(tmp_path / "a.label", np.zeros(5, np.uint32))
    with pytest.raises(RossDataError) as e:
        lidar_io.read_label(tmp_path / "a.label", num_points=6, points_file=tmp_path / "a.bin")
    assert str(e.value) == f"{tmp_path / 'a.label'}: 5 labels (20 bytes) for 6 points of {tmp_path / 'a.bin'} (96 bytes)"
    (tmp_path / "b.label").write_bytes(b"\0" * 10)
    with pytest.raises(RossDataError) as e:
        lidar_io.read_label(tmp_path / "b.label")
    assert str(e.value) == f"{tmp_path / 'b.label'}: size 10 bytes is not a multiple of 4 (one uint32 label per point)"


def test_stamped_files_zero_padded_and_unpadded(tmp_path: Path) -> None:
    for name in ("000104.bin", "7.bin", "0042.bin", "notes.bin", "104.time.npy"):
        (tmp_path / name).write_bytes(b"")
    stamps, paths, ignored = stamped_files(tmp_path, ".bin")
    assert stamps.tolist() == [7, 42, 104]
    assert [p.name for p in paths] == ["7.bin", "0042.bin", "000104.bin"]
    assert ignored == ["notes.bin"]
    (tmp_path / "104.bin").write_bytes(b"")
    with pytest.raises(RossDataError) as e:
        stamped_files(tmp_path, ".bin")
    assert str(e.value) == f"{tmp_path}: 000104.bin and 104.bin are the same stamp 104; keep one"


def _padded_folder(tmp_path: Path) -> Path:
    """A folder-source sequence whose lidar and label files carry zero-padded names."""
    twin = write_synthetic_sequence(tmp_path / "twin", radar_scans=2, points_per_sweep=500)
    seq = tmp_path / "raw" / "s"
    shutil.copytree(twin / "radar", seq / "radar")
    shutil.copy(twin / "calib.yaml", seq / "calib.yaml")
    for src in sorted((twin / "lidar").glob("*.bin")):
        stamp = src.name[:-4]
        make_dir(seq / "lidar")
        shutil.copy(src, seq / "lidar" / f"000{stamp}.bin")
        shutil.copy(src.with_name(f"{stamp}.time.npy"), seq / "lidar" / f"000{stamp}.time.npy")
        make_dir(seq / "labels")
        shutil.copy(twin / "lidar_labels" / f"{stamp}.label", seq / "labels" / f"00{stamp}.label")
    return seq


def test_folder_source_finds_zero_padded_names(tmp_path: Path) -> None:
    seq = _padded_folder(tmp_path)
    rec = FolderRecording(seq)
    sweeps = list(rec.lidar_sweeps())
    assert len(sweeps) == len(list((seq / "lidar").glob("*.bin"))) > 0
    assert all(s.labels is not None and s.time_offset_us.max() > 0 for s in sweeps)
    assert [s.stamp_us for s in sweeps] == sorted(int(p.name[:-4]) for p in (seq / "lidar").glob("*.bin"))


def test_make_dir_and_require_dir(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("x")
    with pytest.raises(RossDataError) as e:
        make_dir(tmp_path / "f", "out_dir")
    assert str(e.value) == f"{tmp_path / 'f'}: out_dir is an existing file, not a folder"
    with pytest.raises(RossDataError) as e:
        make_dir(tmp_path / "f" / "sub", "out_dir")
    assert str(e.value) == f"{tmp_path / 'f' / 'sub'}: out_dir cannot be created: {tmp_path / 'f'} is an existing file, not a folder"
    assert make_dir(tmp_path / "a" / "b").is_dir()
    with pytest.raises(RossDataError) as e:
        require_dir(tmp_path / "f", "raw data folder")
    assert str(e.value) == f"{tmp_path / 'f'}: raw data folder is a file, not a folder"
    with pytest.raises(RossDataError) as e:
        require_dir(tmp_path / "nope", "raw data folder")
    assert str(e.value) == f"{tmp_path / 'nope'}: raw data folder not found"


def _one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_existing_file_as_output_folder_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    twin = write_synthetic_sequence(tmp_path / "raw" / "s", radar_scans=2, points_per_sweep=500)
    afile = tmp_path / "taken"
    afile.write_text("not a folder")
    scan = sorted((twin / "radar").glob("*.png"))[0]
    assert ross_main(["radar", "cart", str(scan), "--out-dir", str(afile), "--resolution-m", "0.5", "--size-px", "32"]) == 2
    assert _one_error_line(capsys) == f"ross radar: error: {afile}: --out-dir is an existing file, not a folder"
    assert ross_main(["labels", f"raw_dir={tmp_path / 'raw'}", f"out_dir={afile}", "progress=false"]) == 2
    assert _one_error_line(capsys) == f"ross labels: error: {afile}: out_dir is an existing file, not a folder"
    assert ross_main(["labels", f"raw_dir={afile}", f"out_dir={tmp_path / 'h5'}", "progress=false"]) == 2
    assert _one_error_line(capsys) == f"ross labels: error: {afile}: raw data folder is a file, not a folder"
    assert ross_main(["sim", "preset=quick", f"out_dir={afile}", "progress=false"]) == 2
    assert _one_error_line(capsys) == f"ross sim: error: {afile}: out_dir is an existing file, not a folder"
