"""No network at run time, no unsafe loading.

* The main commands (``ross sim``, ``labels``, ``train``, ``eval``, ``baseline``, ``report``) run in
  a process whose sockets refuse every internet connection and name lookup and log each try
  (``sitecustomize``); the log must stay empty. A download added anywhere (torchvision weights,
  a hub, a telemetry ping), even one whose error is swallowed, turns it red.
* Every ``torch.load`` in ``ross/`` passes ``weights_only=True``; a checkpoint that unpickles code
  is refused by ``eval``, by a resumed ``train`` and by ``lidar_labels=model``'s reader, and its
  code never runs.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ross.cli import main as ross_main
from ross.models.segmentation import read_checkpoint
from ross.errors import RossConfigError

ROOT = Path(__file__).resolve().parents[1]

GUARD = '''
"""Test guard (tests/test_safety.py): internet sockets and name lookups fail and are logged."""
import os, socket

_LOG = os.environ["ROSS_NETWORK_LOG"]


def _refuse(what):
    with open(_LOG, "a") as f:
        f.write(f"{os.getpid()} {what}\\n")
    raise OSError(f"network disabled by the test: {what}")


_connect, _connect_ex = socket.socket.connect, socket.socket.connect_ex


def connect(self, address):
    if self.family in (socket.AF_INET, socket.AF_INET6):
        _refuse(f"connect {address!r}")
    return _connect(self, address)


def connect_ex(self, address):
    if self.family in (socket.AF_INET, socket.AF_INET6):
        _refuse(f"connect_ex {address!r}")
    return _connect_ex(self, address)


def getaddrinfo(host, *args, **kwargs):
    _refuse(f"getaddrinfo {host!r}")


socket.socket.connect, socket.socket.connect_ex = connect, connect_ex
socket.getaddrinfo = getaddrinfo
socket.gethostbyname = lambda host: _refuse(f"gethostbyname {host!r}")
'''

SCRIPT = '''
import json, os, sys, urllib.request
from pathlib import Path
from ross.cli import main

# the guard is active: a download fails and is logged (the test expects exactly this one line)
try:
    urllib.request.urlopen("http://example.com", timeout=5)
    sys.exit("the network guard let a request through")
except OSError:
    pass
tiny = ["data=h5", "data.root=h5", "data.batch_size=2", "data.num_workers=0", "trainer=cpu",
        "trainer.max_steps=2", "trainer.val_check_interval=2", "trainer.enable_progress_bar=false",
        "model=deeplabv3_compact", "model.width=4", "logger=many_loggers", f"paths.root_dir={os.getcwd()}"]
steps = [
    ["sim", "preset=quick", "out_dir=twin", "progress=false", "sequences.radar_scans=[2,2]", "lidar.columns=256"],
    ["labels", "raw_dir=twin", "out_dir=h5", "progress=false", "workers=2"],
    ["train", *tiny],
]
for argv in steps:
    if main(argv) != 0:
        sys.exit(f"ross {argv[0]} failed")
(ckpt,) = Path("outputs/train/runs").glob("*/checkpoints/last.ckpt")
for argv in (["eval", f"ckpt_path={ckpt}", *tiny],
             ["baseline", "majority", "--data", "h5", "--classes", "cls3", "--out", "baselines/majority"],
             ["report", "outputs", "--out", "table.md"]):
    if main(argv) != 0:
        sys.exit(f"ross {argv[0]} failed")
'''


def test_the_main_commands_run_with_the_network_disabled(tmp_path: Path) -> None:
    guard = tmp_path / "guard"
    guard.mkdir()
    (guard / "sitecustomize.py").write_text(GUARD)
    log = tmp_path / "network.log"
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(guard), str(ROOT)]), "ROSS_NETWORK_LOG": str(log),
           "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore", "HYDRA_FULL_ERROR": "1",
           "ROSS_DATA_DIR": str(work / "data")}
    res = subprocess.run([sys.executable, "-c", SCRIPT], cwd=work, env=env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-4000:]
    tries = log.read_text().splitlines()
    assert len(tries) == 1 and "example.com" in tries[0], f"network tried at run time: {tries}"
    assert (work / "table.md").is_file() and list(work.glob("outputs/eval/runs/*/results.json"))


def _calls_to_torch_load(path: Path) -> list[ast.Call]:
    return [node for node in ast.walk(ast.parse(path.read_text(), str(path)))
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "load"
            and isinstance(node.func.value, ast.Name) and node.func.value.id == "torch"]


def test_every_torch_load_is_weights_only() -> None:
    calls = {path: _calls_to_torch_load(path) for path in (ROOT / "ross").rglob("*.py")}
    found = [(path, call) for path, cs in calls.items() for call in cs]
    assert found, "no torch.load found: the scan is broken"
    for path, call in found:
        kw = {k.arg: k.value for k in call.keywords}
        assert isinstance(kw.get("weights_only"), ast.Constant) and kw["weights_only"].value is True, \
            f"{path.relative_to(ROOT)}:{call.lineno}: torch.load without weights_only=True"
    from ross.train import WEIGHTS_ONLY

    assert WEIGHTS_ONLY == {"weights_only": True}  # Lightning's own loads (resume, validate the best)


class _Payload:
    """Unpickling it runs code: it creates the file ``marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


@pytest.fixture()
def evil_checkpoint(tmp_path: Path) -> tuple[Path, Path]:
    """A checkpoint-shaped file whose unpickling would create ``marker``."""
    marker = tmp_path / "code_ran"
    path = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "loops": {}, "hyper_parameters": {"class_names": ["ground", "bushes", "obstacles"]},
                "payload": _Payload(marker)}, path)
    return path, marker


def test_a_checkpoint_that_unpickles_code_is_refused_and_never_runs(evil_checkpoint, tmp_path: Path, capsys) -> None:
    path, marker = evil_checkpoint
    with pytest.raises(RossConfigError, match="not a readable torch file"):
        read_checkpoint(path)
    from h5_fixtures import write_dataset

    data = write_dataset(tmp_path / "h5", ("a", "b"), n=2, size_px=64)
    common = ["data=h5", f"data.root={data}", "data.num_workers=0", "trainer=cpu", "model=deeplabv3_compact",
              "model.width=4", f"paths.log_dir={tmp_path / 'logs'}", "trainer.max_steps=1"]
    assert ross_main(["eval", f"ckpt_path={path}", *common]) == 2
    assert ross_main(["train", f"ckpt_path={path}", *common]) == 2
    err = capsys.readouterr().err
    assert err.count(f"{path}: not a readable torch file") == 2, err
    assert not marker.exists()
