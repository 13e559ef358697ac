"""The catalogue of bad inputs (docs/bad_inputs.md): each one, given to the command that reads it,
is one error line naming the file or key, exit code 2, and no output left behind.

Each case builds a tiny valid input (a synthetic recording, 64 px HDF5 files, a tiny checkpoint),
breaks one thing, runs the command in-process (``ross.cli.main``) and checks: the exit code, that
exactly one ``ross ...: error:`` line was printed, that it holds the case's expected words (the
file or key, and what was expected or what to do), and that no new file appeared in the case's
folder (the output folder, the run folder of ``ross train``/``eval``). A label run's lock file
(``<out_dir>/.labels.lock``, empty) is not output. The table in docs/bad_inputs.md is this list.
"""

from __future__ import annotations

import errno
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from h5_fixtures import write_dataset
from ross.cli import main as ross_main
from ross.datasets.labelgen.synthetic import write_synthetic_sequence

TINY_TRAIN = ["data.batch_size=2", "data.num_workers=0", "model=deeplabv3_compact", "model.width=4", "trainer=cpu",
              "trainer.max_steps=1", "trainer.val_check_interval=1", "trainer.enable_progress_bar=false",
              "trainer.enable_model_summary=false", "logger=csv"]


@dataclass(frozen=True)
class Case:
    """``make(tmp) -> argv`` breaks one input under ``tmp``; the error line holds every word of ``expect``."""

    name: str
    make: Callable[[Path], list[str]]
    expect: tuple[str, ...]


# -- inputs -------------------------------------------------------------------------------------

def _raw(tmp: Path) -> Path:
    """``tmp/raw/seq_a``: a complete synthetic recording of 3 radar scans."""
    write_synthetic_sequence(tmp / "raw" / "seq_a", radar_scans=3)
    return tmp / "raw" / "seq_a"


def _labels(tmp: Path, *extra: str) -> list[str]:
    return ["labels", f"raw_dir={tmp / 'raw'}", f"out_dir={tmp / 'out'}", "workers=1", "progress=false", *extra]


def _first(folder: Path, pattern: str) -> Path:
    return sorted(folder.glob(pattern))[0]


def _broken_labels(mutate: Callable[[Path], object], *extra: str) -> Callable[[Path], list[str]]:
    def make(tmp: Path) -> list[str]:
        mutate(_raw(tmp))
        return _labels(tmp, *extra)
    return make


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def _truncate(path: Path, keep: int) -> None:
    path.write_bytes(path.read_bytes()[:keep])


def _h5(tmp: Path) -> Path:
    """``tmp/h5``: three 64 px sequences (a, b train; c val) of 4 scans."""
    return write_dataset(tmp / "h5", ("a", "b", "c"), n=4, size_px=64)


def _train(tmp: Path, *extra: str) -> list[str]:
    return ["train", "data=h5", f"data.root={tmp / 'h5'}", *TINY_TRAIN, f"paths.log_dir={tmp / 'logs'}", *extra]


def _broken_h5(mutate: Callable[[h5py.File], object]) -> Callable[[Path], list[str]]:
    def make(tmp: Path) -> list[str]:
        with h5py.File(_h5(tmp) / "a.h5", "r+") as f:
            mutate(f)
        return _train(tmp)
    return make


def _replace(f: h5py.File, name: str, data: np.ndarray) -> None:
    del f[name]
    f.create_dataset(name, data=data)


def _checkpoint(tmp: Path, **overrides: str) -> Path:
    """A real 1-step training checkpoint (classes cls3, compact DeepLabv3 width 4) at ``tmp/ckpt/last.ckpt``."""
    from ross.config import compose
    from ross.train import train

    from omegaconf import open_dict

    cfg = compose("train", ["data=h5", f"data.root={_h5(tmp)}", *TINY_TRAIN, "logger=none",
                            *[f"{k}={v}" for k, v in overrides.items()]])
    with open_dict(cfg):
        cfg.paths.output_dir = str(tmp / "ckpt")
        cfg.paths.log_dir = str(tmp / "ckpt")
    train(cfg)
    shutil.rmtree(tmp / "logs", ignore_errors=True)
    return tmp / "ckpt" / "checkpoints" / "last.ckpt"


def _eval(tmp: Path, ckpt: Path, *extra: str) -> list[str]:
    return ["eval", f"ckpt_path={ckpt}", "data=h5", f"data.root={tmp / 'h5'}", *TINY_TRAIN,
            f"paths.log_dir={tmp / 'logs'}", *extra]


class _Payload:
    def __reduce__(self):
        return (os.system, ("echo unpickled > /dev/null",))


def _pickle_ckpt(tmp: Path) -> list[str]:
    _h5(tmp)
    path = tmp / "evil.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"class_names": ["ground", "bushes", "obstacles"]},
                "x": _Payload()}, path)
    return _eval(tmp, path)


def _disk_full(tmp: Path, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The HDF5 writer's file system is full: h5py's dataset writes raise ENOSPC."""
    from ross.datasets import h5format

    real = h5format.SequenceWriter.append

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(h5format.SequenceWriter, "append", full)
    del real
    _raw(tmp)
    return _labels(tmp)


def _predict(tmp: Path, ckpt: Path, inp: Path, *extra: str) -> list[str]:
    return ["predict", f"ckpt={ckpt}", f"input={inp}", f"out={tmp / 'pred'}", "progress=false", *extra]


def _saved(path: Path, obj: object) -> Path:
    torch.save(obj, path)
    return path


def _without_input_record(tmp: Path) -> Path:
    """A real checkpoint as a run older than ``ross predict`` wrote it (no ``hyper_parameters.inference``)."""
    ckpt = torch.load(_checkpoint(tmp), map_location="cpu", weights_only=True)
    del ckpt["hyper_parameters"]["inference"]
    return _saved(tmp / "old.ckpt", ckpt)


def _lidar_ckpt(tmp: Path) -> Path:
    return _saved(tmp / "lidar.ckpt", {"state_dict": {}, "hyper_parameters": {
        "class_names": ["ground", "bushes", "obstacles"], "net_config": {"_target_": "ross.models.cylinder3d"},
        "rellis_ids": [3, 19, 4]}})


def _sim(tmp: Path, *extra: str) -> list[str]:
    return ["sim", "preset=quick", f"out_dir={tmp / 'twin'}", "progress=false", "sequences.radar_scans=[2,2]",
            "lidar.columns=128", *extra]


def _sim_other_config(tmp: Path) -> list[str]:
    assert ross_main(_sim(tmp)) == 0
    return _sim(tmp, "seed=1")


CASES = [
    # ross labels: the recording
    Case("raw folder missing", lambda t: _labels(t), ("raw", "raw data folder not found")),
    Case("raw folder empty", lambda t: (t / "raw").mkdir() or _labels(t), ("raw", "no complete sequence folders")),
    Case("sequence incomplete (no meta.yaml)", _broken_labels(lambda s: (s / "meta.yaml").unlink()),
         ("raw", "meta.yaml")),
    Case("calib.yaml missing", _broken_labels(lambda s: (s / "calib.yaml").unlink()),
         ("seq_a/calib.yaml", "not found")),
    Case("calib.yaml corrupt (not YAML)", _broken_labels(lambda s: (s / "calib.yaml").write_text("T: [[1, 0\n  : -")),
         ("seq_a/calib.yaml", "not valid YAML")),
    Case("calib.yaml wrong type (a string matrix)",
         _broken_labels(lambda s: _edit(s / "calib.yaml", "T_radar_lidar:", "T_radar_lidar: abc\nX:")),
         ("seq_a/calib.yaml", "malformed calibration")),
    Case("calib.yaml wrong shape (3x3 extrinsic)",
         _broken_labels(lambda s: (s / "calib.yaml").write_text("T_radar_lidar: [[1,0,0],[0,1,0],[0,0,1]]\n")),
         ("seq_a/calib.yaml", "T_radar_lidar", "4x4")),
    Case("calib.yaml NaN in the extrinsic", _broken_labels(lambda s: _edit(s / "calib.yaml", "-0.3", ".nan")),
         ("seq_a/calib.yaml", "T_radar_lidar", "rigid transform")),
    Case("radar PNG truncated", _broken_labels(lambda s: _truncate(_first(s / "radar", "*.png"), 200)),
         ("seq_a/radar/", ".png", "not a readable PNG")),
    Case("radar PNG empty (0 bytes)", _broken_labels(lambda s: _truncate(_first(s / "radar", "*.png"), 0)),
         ("seq_a/radar/", ".png", "not a readable PNG")),
    Case("lidar .bin truncated", _broken_labels(lambda s: _truncate(_first(s / "lidar", "*.bin"), 1001)),
         ("seq_a/lidar/", ".bin", "not a multiple of 16")),
    Case("lidar points NaN",
         _broken_labels(lambda s: (lambda p: p.write_bytes(np.full((100, 4), np.nan, np.float32).tobytes()
                                                           + p.read_bytes()[1600:]))(_first(s / "lidar", "*.bin"))),
         ("seq_a", "NaN", "accumulate.drop_nonfinite=true")),
    Case("lidar labels of another length", _broken_labels(lambda s: _truncate(_first(s / "lidar_labels", "*.label"), 400)),
         ("seq_a/lidar_labels/", ".label", "100 labels (400 bytes) for")),
    Case("poses: duplicate timestamps",
         _broken_labels(lambda s: (lambda p: p.write_text("\n".join([p.read_text().splitlines()[0]] * 2
                                                                     + p.read_text().splitlines()[1:]) + "\n"))(
             s / "truth" / "poses_lidar.txt")),
         ("truth/poses_lidar.txt", "not strictly increasing")),
    Case("poses: time runs backwards",
         _broken_labels(lambda s: (lambda p: p.write_text("\n".join(reversed(p.read_text().splitlines())) + "\n"))(
             s / "truth" / "poses_lidar.txt")),
         ("truth/poses_lidar.txt", "not strictly increasing")),
    Case("poses file missing (odometry=poses_file)",
         _broken_labels(lambda s: None, "odometry=poses_file", "odometry.path=/nonexistent/poses.txt"),
         ("/nonexistent/poses.txt",)),
    # ross labels: the config
    Case("unknown key (typo)", _broken_labels(lambda s: None, "grid.size_pxx=64"),
         ("grid.size_pxx", "did you mean grid.size_px?")),
    Case("unknown option (typo)", _broken_labels(lambda s: None, "odometry=kiss_icpp"),
         ("odometry", "did you mean odometry=kiss_icp?")),
    Case("out-of-range value: grid size", _broken_labels(lambda s: None, "grid.size_px=-4"),
         ("size_px=-4", "positive")),
    Case("out-of-range value: voxel size", _broken_labels(lambda s: None, "accumulate.voxel_m=0"),
         ("voxel", "positive")),
    Case("wrong type of value", _broken_labels(lambda s: None, "workers=many"), ("workers", "many")),
    Case("out_dir is a file", lambda t: _raw(t) and (t / "out").write_text("x") and _labels(t), ("out", "not a folder")),
    # ross sim
    Case("sim: out_dir not given", lambda t: ["sim", "preset=quick"], ("out_dir", "required")),
    Case("sim: out-of-range scan count", lambda t: _sim(t, "sequences.radar_scans=[0]"),
         ("sequences.radar_scans[0]=0", "positive integer")),
    Case("sim: trajectory file missing", lambda t: _sim(t, f"trajectory.file={t / 'none.txt'}"),
         ("none.txt", "not found")),
    Case("sim: trajectory file malformed", lambda t: (t / "traj.txt").write_text("1 2 3\n") and _sim(
        t, f"trajectory.file={t / 'traj.txt'}"), ("traj.txt",)),
    Case("sim: wrong units (trajectory times in seconds, not microseconds)", lambda t: (t / "traj.txt").write_text(
        "".join(f"{k} 1 0 0 {k}.0 0 1 0 0 0 0 1 0\n" for k in range(60))) and _sim(t, f"trajectory.file={t / 'traj.txt'}"),
         ("traj.txt", "trajectory lasts 0.0 s")),
    Case("sim: out_dir holds another configuration", _sim_other_config,
         ("different configuration", "seed", "overwrite=true")),
    Case("sim: unknown key (typo)", lambda t: _sim(t, "lidar.colums=64"), ("lidar.colums", "did you mean lidar.columns?")),
    # ross train: the HDF5 training files
    Case("data root missing", lambda t: _train(t), ("h5", "data root not found", "ross labels")),
    Case("HDF5 file truncated", lambda t: _truncate(_h5(t) / "a.h5", 1000) or _train(t), ("a.h5", "not a readable HDF5")),
    Case("HDF5 file empty (0 bytes)", lambda t: _truncate(_h5(t) / "a.h5", 0) or _train(t), ("a.h5", "HDF5")),
    Case("HDF5 dataset missing", _broken_h5(lambda f: f.__delitem__("label")), ("a.h5", "missing dataset /label")),
    Case("HDF5 wrong dtype (float radar)",
         _broken_h5(lambda f: _replace(f, "radar", f["radar"][:].astype(np.float32))), ("a.h5", "/radar", "dtype")),
    Case("HDF5 wrong shape (labels of another size)",
         _broken_h5(lambda f: _replace(f, "label", f["label"][:, :32, :32])), ("a.h5", "/label")),
    Case("HDF5 mismatched lengths (fewer labels than scans)",
         _broken_h5(lambda f: _replace(f, "label", f["label"][:2])), ("a.h5", "/label has 2 scans")),
    Case("HDF5 NaN in the poses", _broken_h5(lambda f: f["pose"].__setitem__(0, np.full((4, 4), np.nan))),
         ("a.h5", "pose")),
    Case("HDF5 duplicate timestamps", _broken_h5(lambda f: f["timestamp"].__setitem__(1, f["timestamp"][0])),
         ("a.h5", "timestamp")),
    Case("splits name a missing sequence", lambda t: _h5(t) and _train(t, "data.splits.train=[a,zz]"),
         ("zz",)),
    Case("training: out-of-range batch size", lambda t: _h5(t) and _train(t, "data.batch_size=0"),
         ("data.batch_size=0", "positive")),
    # ross eval: checkpoints
    Case("eval: checkpoint missing", lambda t: _h5(t) and _eval(t, t / "none.ckpt"), ("none.ckpt", "not found")),
    Case("eval: checkpoint not a torch file", lambda t: _h5(t) and (t / "x.ckpt").write_text("hello") and _eval(
        t, t / "x.ckpt"), ("x.ckpt", "not a readable torch file")),
    Case("eval: a pickle where weights are expected", _pickle_ckpt, ("evil.ckpt", "not a readable torch file")),
    Case("eval: checkpoint of other classes", lambda t: _eval(t, _checkpoint(t), "classes=cls2_1"),
         ("last.ckpt", "trained for classes", "classes=")),
    Case("eval: checkpoint of another model", lambda t: _eval(t, _checkpoint(t), "model.width=8"),
         ("last.ckpt", "does not match the network", "build the model it was trained with")),
    Case("train: resume from a checkpoint of other classes", lambda t: _train(t, f"ckpt_path={_checkpoint(t)}",
                                                                              "classes=cls2_2"),
         ("last.ckpt", "trained for classes")),
    # ross predict: the checkpoint, the input, the output folder
    Case("predict: checkpoint missing", lambda t: _predict(t, t / "none.ckpt", _h5(t)), ("none.ckpt", "not found")),
    Case("predict: not a radar checkpoint (a plain tensor file)",
         lambda t: _predict(t, _saved(t / "weights.pt", {"w": torch.zeros(2)}), _h5(t)),
         ("weights.pt", "not a ross radar checkpoint")),
    Case("predict: a LIDAR checkpoint", lambda t: _predict(t, _lidar_ckpt(t), _h5(t)),
         ("lidar.ckpt", "LIDAR segmentation checkpoint", "ross lidar-label")),
    Case("predict: checkpoint without its input record (an older run)",
         lambda t: _predict(t, _without_input_record(t), t / "h5"), ("old.ckpt", "does not record how its input was made")),
    Case("predict: input missing", lambda t: _predict(t, _checkpoint(t), t / "nothing"), ("nothing", "input not found")),
    Case("predict: input of no kind it reads", lambda t: (t / "notes").mkdir() or (t / "notes" / "a.txt").write_text(
        "x") and _predict(t, _checkpoint(t), t / "notes"), ("notes", "not an input ross predict reads", "PNG", "bag")),
    Case("predict: a corrupt radar PNG among the scans",
         lambda t: _truncate(_first(_raw(t) / "radar", "*.png"), 200) or _predict(t, _checkpoint(t), t / "raw" / "seq_a"),
         ("seq_a/radar/", ".png", "not a readable PNG")),
    Case("predict: a grid for an HDF5 input", lambda t: _predict(t, _checkpoint(t), t / "h5", "grid.size_px=32"),
         ("grid.size_px", "HDF5", "own grid")),
    Case("predict: out/<sequence> is another folder",
         lambda t: (t / "pred" / "a").mkdir(parents=True) or (t / "pred" / "a" / "mine.txt").write_text("x") and _predict(
             t, _checkpoint(t), t / "h5"), ("pred/a", "not a ross predict output")),
]

NEEDS_MONKEYPATCH = [Case("full disk while writing the HDF5 file", None, ("seq_a", "No space left"))]  # type: ignore[arg-type]


def _files(folder: Path) -> set[Path]:
    return {p for p in folder.rglob("*") if p.is_file() and p.name not in (".labels.lock", ".sim.lock")}


def _check(case: Case, argv: list[str], tmp: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = _files(tmp)
    capsys.readouterr()
    rc = ross_main(argv)
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("ross ") and ": error: " in ln]
    assert rc == 2, f"{case.name}: exit {rc}\n{err[-3000:]}"
    assert len(lines) == 1, f"{case.name}: {len(lines)} error lines\n{err[-3000:]}"
    for word in case.expect:
        assert word in lines[0], f"{case.name}: {word!r} not in: {lines[0]}"
    new = sorted(str(p.relative_to(tmp)) for p in _files(tmp) - before)
    assert not new, f"{case.name}: left {new}"


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input(case: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _check(case, case.make(tmp_path), tmp_path, capsys)


def test_bad_input_full_disk(tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch) -> None:
    _check(NEEDS_MONKEYPATCH[0], _disk_full(tmp_path, monkeypatch), tmp_path, capsys)


def test_the_catalogue_has_thirty_kinds_and_the_docs_table_lists_them_all() -> None:
    names = [c.name for c in CASES + NEEDS_MONKEYPATCH]
    assert len(names) >= 30 and len(set(names)) == len(names)
    table = (Path(__file__).resolve().parents[1] / "docs" / "bad_inputs.md").read_text()
    missing = [n for n in names if f"| {n} |" not in table]
    assert not missing, f"docs/bad_inputs.md lacks {missing}"
