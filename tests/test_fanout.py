"""`ross labels -m`: label generation fanned out over Hydra's launchers, one job per sequence.

What it catches: jobs that write splits or a report of their own (a later job's overwrites an
earlier one's), a merge that reports fewer sequences than were built, jobs that lock each other
out (the folder lock taken exclusively) or a plain run that does not wait for them, a failed job
whose merge still writes a splits file naming a sequence that has none, a fan-out whose files
differ from a plain run's.
"""

from __future__ import annotations

import fcntl
import json
import sys
from pathlib import Path

import pytest

from ross.cli import main
from ross.fileio import folder_lock

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_kill_rerun import snapshot  # noqa: E402

SIM = ["sim", "preset=quick", "progress=false", "sequences.radar_scans=[2,2,2]", "sequences.train=2",
       "lidar.columns=256", "world.margin_m=20", "workers=1"]


@pytest.fixture(scope="module")
def twin(tmp_path_factory) -> tuple[Path, dict[str, str]]:
    """A three-sequence twin and the snapshot of a plain `ross labels` run on it."""
    root = tmp_path_factory.mktemp("fanout")
    assert main([*SIM, f"out_dir={root / 'raw'}"]) == 0
    assert main(["labels", f"raw_dir={root / 'raw'}", f"out_dir={root / 'plain'}", "progress=false", "workers=1"]) == 0
    return root / "raw", snapshot(root / "plain")


def data_files(folder: Path) -> dict[str, str]:
    """The snapshot without Hydra's job folder."""
    return {k: v for k, v in snapshot(folder).items() if not k.startswith(".fan_out/") and not k.endswith(".lock")}


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_fan_out_equals_a_plain_run(twin, tmp_path, launcher) -> None:
    if launcher == "joblib":
        pytest.importorskip("hydra_plugins.hydra_joblib_launcher", reason="the `fanout` extra (hydra-joblib-launcher)")
    raw, want = twin
    out = tmp_path / "h5"
    extra = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"] if launcher == "joblib" else []
    assert main(["labels", "-m", f"raw_dir={raw}", f"out_dir={out}", *extra]) == 0
    assert data_files(out) == want  # three files, splits.yaml, the report: as one plain run writes them
    jobs = sorted(p.name for p in (out / ".fan_out").iterdir() if p.is_dir())
    assert jobs == ["0", "1", "2"]  # one job per sequence
    report = json.loads((out / "labels_report.json").read_text())
    assert sorted(report["sequences"]) == ["seq_00", "seq_01", "seq_02"]


def test_fan_out_resumes_and_a_failed_job_stops_the_merge(twin, tmp_path) -> None:
    raw, want = twin
    out = tmp_path / "h5"
    assert main(["labels", f"raw_dir={raw}", f"out_dir={out}", "sequences=[seq_00]", "progress=false"]) == 0
    (out / "splits.yaml").unlink()
    (out / "labels_report.json").unlink()
    before = (out / "seq_00.h5").stat().st_mtime_ns
    broken = tmp_path / "raw"
    broken.mkdir()
    for p in raw.iterdir():  # seq_02 loses its LIDAR sweeps: its job fails
        (broken / p.name).symlink_to(p)
    (broken / "seq_02").unlink()
    (broken / "seq_02").mkdir()
    for p in (raw / "seq_02").iterdir():
        if p.name != "lidar":
            (broken / "seq_02" / p.name).symlink_to(p)
    assert main(["labels", "-m", f"raw_dir={broken}", f"out_dir={out}"]) == 2
    assert (out / "seq_00.h5").stat().st_mtime_ns == before  # fresh: its job skipped it
    assert (out / "seq_01.h5").is_file() and not (out / "seq_02.h5").exists()
    assert not (out / "splits.yaml").exists() and not (out / "labels_report.json").exists()
    assert main(["labels", "-m", f"raw_dir={raw}", f"out_dir={out}"]) == 0  # the same command, repaired
    assert data_files(out) == want


def test_shared_folder_lock_admits_jobs_and_bars_an_exclusive_run(tmp_path) -> None:
    lock = tmp_path / ".labels.lock"
    with folder_lock(tmp_path, lock.name, "job 1", shared=True), folder_lock(tmp_path, lock.name, "job 2", shared=True):
        with open(lock) as f, pytest.raises(BlockingIOError):
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a plain run waits for the jobs
    with folder_lock(tmp_path, lock.name, "plain run"):
        with open(lock) as f, pytest.raises(BlockingIOError):
            fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)  # and a job for the plain run
