"""Run independent jobs in worker processes, with the workers' progress as rich bars: :func:`run_jobs`.

One runner for the twin (one job per sequence) and label generation (one job per sequence).
A job is ``fn(*args, progress=report)``; it calls ``report(bar, advance, total)`` as it goes,
and the parent shows each message at once: the bar named ``bar`` is created on its first
message (with ``total``, None = unknown) and advanced by ``advance``. From worker processes the
messages travel through a manager queue; in-process they go straight to the bars.

Failures reach the caller:

* a :class:`~ross.errors.RossError` (a user's error: bad file, bad value) does not stop the
  other jobs (they are independent, and what they finish stays valid for a resumed run);
  once all have run, one RossError is re-raised as the job raised it (same class, same
  message), so the command line prints it as its one line, and several become one error of
  their class (RossError when the classes differ) whose message joins theirs (each once) with ``"; "``;
* any other exception (a bug, or a worker that died) stops the run: no further job starts,
  and once the running ones end it is re-raised as it is, with the worker's traceback.

Workers die with the parent: on Linux each worker, and the progress queue's manager, asks the
kernel for SIGTERM when its parent ends (``PR_SET_PDEATHSIG``), so a killed ``ross labels`` or
``ross sim`` leaves no process running on (what a worker had half-written is a temporary file,
which the next run removes).
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp
import os
import queue as queue_mod
import signal
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from functools import partial
from multiprocessing.managers import SyncManager
from typing import Any, Literal, TypeVar

from ross.errors import RossError
from ross.progress import ProgressBars

R = TypeVar("R")
#: ``report(bar, advance, total)``: advance the progress bar named ``bar`` (total: None = unknown)
Report = Callable[[str, int, int | None], None]
StartMethod = Literal["spawn", "fork", "forkserver"]


def run_jobs(fn: Callable[..., R], jobs: Sequence[tuple[Any, ...]], *, workers: int = 1,
             start_method: StartMethod = "spawn", progress: bool | Report = True,
             poll_s: float = 0.2) -> list[R]:
    """Run ``fn(*args, progress=report)`` for every ``args`` of ``jobs``; their results in job order.

    Args:
        fn: the job; with ``workers > 1`` it and its arguments and result must pickle (a
            module-level function), and with ``start_method="spawn"`` the calling script needs
            the usual ``if __name__ == "__main__":`` guard.
        jobs: one argument tuple per job.
        workers: processes; at most ``len(jobs)`` are started, and with one (or fewer) the
            jobs run here, one after the other, with no process or queue at all.
        start_method: ``"spawn"`` (safe when the parent has threads: torch, numba) or
            ``"fork"`` (faster to start; the parent's imported modules are inherited).
        progress: True for rich progress bars, False for none (``report`` then does nothing),
            or a callable that receives every ``(bar, advance, total)`` message in this process.
        poll_s: how often (s) the parent looks at the queue and the running jobs.

    Raises:
        RossError: the jobs' RossErrors, once every job has run (see the module docstring).
        Exception: any other exception of a job, as it is (the run stops at the first).
    """
    jobs = list(jobs)
    if not jobs:
        return []
    n_proc = min(int(workers), len(jobs))
    with _Sink(progress) as show:
        if n_proc <= 1:
            outcomes = [_outcome(fn, args, show) for args in jobs]  # a bug propagates from here at once
        else:
            outcomes = _run_pool(fn, jobs, n_proc, start_method, show if progress is not False else None, poll_s)
    return _results(outcomes)


def _silent(bar: str, advance: int, total: int | None) -> None:
    """The ``report`` of a run without progress."""


def _put(queue: Any, bar: str, advance: int, total: int | None) -> None:
    """A worker's ``report``: the message goes to the parent through ``queue``."""
    queue.put((bar, advance, total))


def _call(fn: Callable[..., R], args: tuple[Any, ...], queue: Any) -> R:
    """In a worker: run one job, its progress sent through ``queue`` (None: not sent)."""
    return fn(*args, progress=_silent if queue is None else partial(_put, queue))


def _outcome(fn: Callable[..., R], args: tuple[Any, ...], report: Report) -> tuple[bool, Any]:
    """In this process: ``(True, result)`` or ``(False, its RossError)`` of one job."""
    try:
        return True, fn(*args, progress=report)
    except RossError as e:  # raised by _results once every job has run
        return False, e


def _is_bug(future: Any) -> bool:
    """Whether a finished job ended with an exception that is not a RossError."""
    return not future.cancelled() and not isinstance(future.exception(), (RossError, type(None)))


def _future_outcome(future: Any) -> tuple[bool, Any]:
    """``(True, result)``, ``(False, exception)``, or ``(False, None)`` for a job never started."""
    if future.cancelled():
        return False, None
    error = future.exception()
    return (True, future.result()) if error is None else (False, error)


def _run_pool(fn: Callable[..., R], jobs: list[tuple[Any, ...]], workers: int, start_method: str,
              show: Report | None, poll_s: float) -> list[tuple[bool, Any]]:
    """Every job in a pool of ``workers`` processes; their progress to ``show`` (None: not sent)."""
    ctx = mp.get_context(start_method)
    manager = None
    if show is not None:
        manager = SyncManager(ctx=ctx)
        manager.start(die_with_parent, (os.getpid(),))
    try:
        queue = manager.Queue() if manager is not None else None
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=die_with_parent,
                                 initargs=(os.getpid(),)) as pool:
            futures = [pool.submit(_call, fn, args, queue) for args in jobs]
            pending = set(futures)
            while pending:
                if queue is None:
                    done, pending = wait(pending, return_when=FIRST_COMPLETED)
                else:
                    _drain(queue, show, poll_s)
                    done = {f for f in pending if f.done()}
                    pending -= done
                if any(_is_bug(f) for f in done):
                    for f in pending:
                        f.cancel()  # those not started yet; the running ones end
            if queue is not None:
                _drain(queue, show, 0.0)  # a job's messages are queued before its result is
        return [_future_outcome(f) for f in futures]
    finally:
        if manager is not None:
            manager.shutdown()


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent_pid: int) -> None:
    """In a worker process: be sent SIGTERM when the parent ends (Linux; elsewhere nothing), and
    end now if the parent already has (it died before this ran)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):  # no prctl in this libc: workers outlive a killed parent
        return
    if os.getppid() != parent_pid:
        os.kill(os.getpid(), signal.SIGTERM)


def _drain(queue: Any, show: Report, timeout: float) -> None:
    """Show every queued message, waiting up to ``timeout`` s for messages to come."""
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        try:
            item = queue.get(timeout=left) if left > 0 else queue.get_nowait()
        except (queue_mod.Empty, EOFError):
            return
        show(*item)


def _results(outcomes: list[tuple[bool, Any]]) -> list[Any]:
    """The results, or the failures raised as the module docstring says."""
    if all(ok for ok, _ in outcomes):
        return [r for _, r in outcomes]
    errors = [e for ok, e in outcomes if not ok and e is not None]
    bugs = [e for e in errors if not isinstance(e, RossError)]
    if bugs:
        raise bugs[0]
    if len(errors) == 1:
        raise errors[0]
    cls = type(errors[0]) if all(type(e) is type(errors[0]) for e in errors) else RossError
    raise cls("; ".join(dict.fromkeys(str(e) for e in errors))) from None  # each message once


class _Sink:
    """The parent's side of ``progress``: rich bars (True), nothing (False), or the caller's callable."""

    def __init__(self, progress: bool | Report) -> None:
        self.user = progress if callable(progress) else None
        self.bars = ProgressBars(show=progress is True)

    def __enter__(self) -> Report:
        if self.user is not None:
            return self.user
        if not self.bars.show:
            return _silent
        return self.bars.__enter__().advance

    def __exit__(self, *exc: Any) -> None:
        self.bars.__exit__(*exc)
