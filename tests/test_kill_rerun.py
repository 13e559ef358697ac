"""Kill and rerun (slow): ``ross sim`` (with its ROS 2 bag export), ``ross labels`` and label
generation inside ``ross train``'s ``prepare_data()`` SIGKILLed at 5 random moments each, then run again, equal an uninterrupted run and leave no temporary file; two runs started on one
output at once both succeed (one waits for the other's lock) with the same result.

What it catches: a rerun that trusts a half-written file (a sequence folder without meta.yaml,
an HDF5 file without its rename, a bag folder before its rename), temporary files of atomic writes left behind, two runs that
write the same folder at once. The 20-moment run is in benchmarks/README.md
(``benchmarks/bench_kill_rerun.py``, which this test runs).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from bench_kill_rerun import kill_and_rerun  # noqa: E402

pytestmark = pytest.mark.slow


def test_kill_at_five_moments_then_rerun_equals_the_uninterrupted_run(tmp_path: Path) -> None:
    results = kill_and_rerun(5, seed=1, work=tmp_path / "work")
    assert results["problems"] == []
    assert len(results["kills"]) == 15 and sum(not k["finished_first"] for k in results["kills"]) >= 12
    for name in ("sim", "labels", "train"):
        assert results[f"{name}_twice"]["exit_codes"] == [0, 0]
        assert results[f"{name}_twice"]["waited"] >= 1  # the second run found the first one's lock
