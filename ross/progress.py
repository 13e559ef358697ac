"""Named rich progress bars, the one implementation every command and runner draws with.

Each bar shows its count, the time elapsed and an ETA (rich's estimate from the recent rate).

:class:`ProgressBars` is a context manager holding one bar per name, created on its first update
(``advance`` by a step or ``set`` to a count; ``total`` None = unknown). :func:`bar_callback`
turns one bar into a ``(done, total)`` callback for code that reports counts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class ProgressBars:
    """Rich bars by name; with ``show=False`` every call does nothing.

    Args:
        show: draw the bars.
        transient: remove them from the terminal when the context ends.
    """

    def __init__(self, show: bool = True, *, transient: bool = False) -> None:
        self.show, self.transient = bool(show), bool(transient)
        self._bars: Any = None
        self._tasks: dict[str, Any] = {}

    def __enter__(self) -> "ProgressBars":
        if self.show:
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self._bars = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                  TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                                  transient=self.transient)
            self._bars.start()
        return self

    def _task(self, bar: str, total: int | None) -> Any:
        if bar not in self._tasks:
            self._tasks[bar] = self._bars.add_task(bar, total=total)
        return self._tasks[bar]

    def advance(self, bar: str, advance: int, total: int | None = None) -> None:
        """Advance the bar named ``bar`` by ``advance`` steps."""
        if self._bars is not None:
            self._bars.update(self._task(bar, total), advance=advance, total=total)

    def set(self, bar: str, done: int, total: int | None = None) -> None:
        """Set the bar named ``bar`` to ``done`` steps."""
        if self._bars is not None:
            self._bars.update(self._task(bar, total), completed=done, total=total)

    def __exit__(self, *exc: Any) -> None:
        if self._bars is not None:
            self._bars.stop()
            self._bars = None
            self._tasks.clear()


def bar_callback(label: str) -> Callable[[int, int], None]:
    """A ``(done, total)`` callback drawing one transient bar ``label``; it closes when ``done >= total``."""
    bars = ProgressBars(transient=True)
    state = {"open": False}

    def update(done: int, total: int) -> None:
        if not state["open"]:
            bars.__enter__()
            state["open"] = True
        bars.set(label, done, total)
        if done >= total:
            bars.__exit__(None, None, None)
            state["open"] = False

    return update
