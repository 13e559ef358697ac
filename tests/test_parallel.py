"""ross.parallel.run_jobs: results in job order, progress messages, errors, both start methods."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter

import pytest

from ross.errors import RossConfigError, RossDataError, RossError
from ross.parallel import run_jobs


def _square(x: int, delay_s: float, *, progress) -> int:
    """A job: three progress messages, a sleep (so later jobs can finish first), ``x * x``."""
    for _ in range(3):
        progress(f"job {x}", 1, 3)
    time.sleep(delay_s)
    return x * x


def _fail(x: int, error: str, *, progress) -> int:
    progress(f"job {x}", 1, None)
    if error == "data":
        raise RossDataError(f"job {x}: bad file /data/{x}.bin")
    if error == "config":
        raise RossConfigError(f"job {x}: bad value")
    if error == "bug":
        raise ValueError(f"job {x}: a bug")
    return x


CASES = [(1, "spawn"), (2, "spawn"), (2, "fork")]


@pytest.mark.parametrize("workers,start_method", CASES)
def test_results_in_job_order_and_every_message_arrives(workers: int, start_method: str) -> None:
    messages: list[tuple] = []
    jobs = [(x, 0.1 * (3 - x)) for x in range(4)]  # later jobs finish first
    out = run_jobs(_square, jobs, workers=workers, start_method=start_method,
                   progress=lambda *m: messages.append(m))
    assert out == [0, 1, 4, 9]
    assert Counter(bar for bar, _, _ in messages) == {f"job {x}": 3 for x in range(4)}
    assert all(advance == 1 and total == 3 for _, advance, total in messages)


@pytest.mark.parametrize("workers,start_method", CASES)
def test_a_workers_ross_error_reaches_the_caller_as_it_was(workers: int, start_method: str) -> None:
    with pytest.raises(RossDataError, match=r"^job 1: bad file /data/1\.bin$"):
        run_jobs(_fail, [(0, ""), (1, "data"), (2, "")], workers=workers, start_method=start_method, progress=False)


def test_several_ross_errors_make_one_message_and_the_other_jobs_still_run() -> None:
    with pytest.raises(RossDataError, match=r"^job 0: bad file /data/0\.bin; job 2: bad file /data/2\.bin$"):
        run_jobs(_fail, [(0, "data"), (1, ""), (2, "data")], workers=2, start_method="spawn", progress=False)
    seen: list[tuple] = []
    with pytest.raises(RossError, match="job 0: bad file.*; job 1: bad value") as info:
        run_jobs(_fail, [(0, "data"), (1, "config"), (2, "")], workers=1, progress=lambda *m: seen.append(m))
    assert type(info.value) is RossError  # mixed classes: the base class
    assert [bar for bar, _, _ in seen] == ["job 0", "job 1", "job 2"]  # job 2 ran after the errors


@pytest.mark.parametrize("workers", [1, 2])
def test_a_bug_is_raised_as_it_is_and_stops_the_run(workers: int) -> None:
    seen: list[tuple] = []
    with pytest.raises(ValueError, match="job 0: a bug"):
        run_jobs(_fail, [(0, "bug"), (1, "data")], workers=workers, start_method="fork",
                 progress=lambda *m: seen.append(m))
    if workers == 1:
        assert [bar for bar, _, _ in seen] == ["job 0"]  # job 1 never started


@pytest.mark.parametrize("workers", [1, 2])
def test_rich_bars_and_silence(workers: int, capsys: pytest.CaptureFixture) -> None:
    assert run_jobs(_square, [(2, 0.0), (3, 0.0)], workers=workers, start_method="fork", progress=True) == [4, 9]
    assert run_jobs(_square, [(2, 0.0)], workers=workers, progress=False) == [4]
    assert run_jobs(_square, [], workers=workers) == []


_ORPHAN_SCRIPT = """
import os, sys, time
from ross.parallel import run_jobs

def job(folder, *, progress):
    open(os.path.join(folder, str(os.getpid())), "w").close()
    time.sleep(120)

if __name__ == "__main__":
    run_jobs(job, [(sys.argv[1],)] * 2, workers=2, start_method=sys.argv[2], progress=True)
"""


def _children(pid: int) -> set[int]:
    """The live descendants of ``pid`` (from /proc; zombies are not alive)."""
    parent: dict[int, int] = {}
    for d in os.listdir("/proc"):
        try:
            fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if d.isdigit() and fields[0] != "Z":
            parent[int(d)] = int(fields[1])
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = {c for c, pp in parent.items() if pp == p}
        out |= kids
        todo += list(kids)
    return out


def _alive(pid: int) -> bool:
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
@pytest.mark.parametrize("start_method", ["spawn", "fork"])
def test_workers_end_when_the_parent_is_killed(tmp_path, start_method: str) -> None:
    """SIGKILL of the parent (no clean-up can run in it) ends its workers and its queue's manager."""
    script = tmp_path / "run.py"
    script.write_text(_ORPHAN_SCRIPT)
    (tmp_path / "pids").mkdir()
    parent = subprocess.Popen([sys.executable, str(script), str(tmp_path / "pids"), start_method],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 90
    while len(os.listdir(tmp_path / "pids")) < 2 and time.monotonic() < deadline and parent.poll() is None:
        time.sleep(0.1)
    workers = {int(p) for p in os.listdir(tmp_path / "pids")}
    assert len(workers) == 2, "the jobs did not start"
    helpers = _children(parent.pid)
    assert workers <= helpers and len(helpers) > 2  # the two workers and the manager, at least
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 20
    while any(_alive(p) for p in helpers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in helpers if _alive(p)], "processes of the killed run are still running"
