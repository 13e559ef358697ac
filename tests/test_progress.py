"""The one progress-bar helper: named bars advanced or set, silent when not shown."""

from __future__ import annotations

from ross.progress import ProgressBars, bar_callback


def test_bars_are_created_by_name_and_count_advances_and_sets():
    with ProgressBars(show=True, transient=True) as bars:
        bars.advance("sweeps", 2, 10)
        bars.advance("sweeps", 3, 10)
        bars.set("scans", 4, 8)
        tasks = {t.description: (t.completed, t.total) for t in bars._bars.tasks}
    assert tasks == {"sweeps": (5, 10), "scans": (4, 8)}
    assert bars._bars is None  # stopped on exit


def test_hidden_bars_do_nothing_and_a_callback_closes_when_done():
    with ProgressBars(show=False) as bars:
        bars.advance("x", 1, None)
        assert bars._bars is None
    update = bar_callback("sweeps")
    for done in range(1, 4):
        update(done, 3)  # opens on the first call, closes at 3 / 3
    update(1, 2)  # and opens again for the next run
    update(2, 2)


def test_bars_show_an_eta():
    from rich.progress import TimeRemainingColumn

    with ProgressBars(show=True, transient=True) as bars:
        assert any(isinstance(c, TimeRemainingColumn) for c in bars._bars.columns)


def test_labels_run_bar_counts_every_step_of_every_sequence(tmp_path):
    """``ross labels``' whole-run bar (the run's ETA): each sequence's sweeps and scans advance it, and
    its total is what they add up to."""
    from ross.datasets.labelgen.runner import ALL_BAR, _run_one, run_steps
    from ross.datasets.labelgen.synthetic import write_synthetic_sequence
    from ross.datasets.sources.twin import TwinRecording

    write_synthetic_sequence(tmp_path / "raw" / "s", radar_scans=3, points_per_sweep=500, azimuths=32, bins=64)
    cfg = {"raw_dir": str(tmp_path / "raw"), "source": {"kind": "twin"}, "odometry": {"kind": "truth"},
           "grid": {"size_px": 32, "resolution_m": 0.5}}
    total = run_steps(cfg, TwinRecording(tmp_path / "raw" / "s"))
    calls = []
    _run_one(cfg, "s", str(tmp_path / "s.h5"), total, progress=lambda bar, n, t: calls.append((bar, n, t)))
    steps = [(n, t) for bar, n, t in calls if bar == ALL_BAR]
    assert sum(n for n, _ in steps) == total == 3 + len(list((tmp_path / "raw" / "s" / "lidar").glob("*.bin")))
    assert {t for _, t in steps} == {total}
    assert run_steps({**cfg, "odometry": {"kind": "kiss_icp"}}, TwinRecording(tmp_path / "raw" / "s")) == total + total - 3
