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
