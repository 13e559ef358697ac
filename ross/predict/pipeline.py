"""``ross predict``: a trained radar checkpoint run on new scans, written per sequence.

```
<out>/<sequence>/
  classes.npz          classes (N, H, W) uint8 training ids (the argmax), confidence (N, H, W) float16 (its
                       softmax probability), timestamp_us (N,) int64, scan (N,) int64 (index in the sequence),
                       class_names (K,) str, colours (K, 3) uint8 RGB
  overlay/<t_us>.png   the radar in grey, each class tinted in its colour, a legend below
  <sequence>.gif       the overlays animated, looping (at most gif_max_frames, evenly spaced)
  predict.json         checkpoint, input, grid, scans, class shares, mean confidence, notices
```

The input of each scan is made exactly as in training: :class:`~ross.datasets.radarseg.RadarSegDataset`
over the sequence's HDF5 file (:mod:`ross.predict.inputs`) with the checkpoint's own ``frames``,
``first_frames`` and normalisation (kind, base and the training split's mean/std,
:mod:`ross.models.radar_inference`); with ``first_frames: skip`` the first ``frames - 1`` scans are
not predicted, as they were not samples. Class ``k`` is drawn in the RELLIS-3D colour of the first
class of its group (:func:`ross.taxonomy.class_colours`). Every check (the options, the checkpoint,
the input and all its scans, the output folder) comes before the first write; each sequence folder
is written under a temporary name and renamed when complete (:func:`ross.fileio.atomic_dir`).
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import torch

from ross.analysis.overlay import class_overlay
from ross.datasets.radarseg import RadarSegDataset
from ross.datasets.transforms import Normalization
from ross.errors import WRITE_ERRNOS, RossConfigError, RossDataError, write_error
from ross.fileio import atomic_dir, make_dir, write_gif, write_png, write_text
from ross.models.radar_inference import RadarModel, load_radar_model
from ross.predict.inputs import BagOptions, InputSequence, PngOptions, open_inputs
from ross.progress import ProgressBars
from ross.taxonomy import build_remap, class_colours

#: the file that marks a folder as a ``ross predict`` output (which a later run may replace)
MARKER = "predict.json"


@dataclass(frozen=True)
class GridOptions:
    """``grid.*``: the Cartesian grid of PNG and bag inputs; None = the checkpoint's (its training grid)."""

    size_px: int | None = None
    resolution_m: float | None = None


@dataclass(frozen=True)
class PredictOptions:
    """conf/predict/predict.yaml."""

    ckpt: str
    input: str
    out: str
    grid: GridOptions = field(default_factory=GridOptions)
    png: PngOptions = field(default_factory=PngOptions)
    bag: BagOptions = field(default_factory=BagOptions)
    batch_size: int = 8
    device: str = "auto"
    gif_fps: float = 4.0
    gif_max_frames: int = 200
    progress: bool = True

    def __post_init__(self) -> None:
        for key in ("batch_size", "gif_max_frames"):
            if getattr(self, key) < 1:
                raise RossConfigError(f"{key}={getattr(self, key)!r}; expected a positive integer")
        if not self.gif_fps > 0:
            raise RossConfigError(f"gif_fps={self.gif_fps!r}; expected a positive number of frames per second")
        g = self.grid
        if (g.size_px is not None and g.size_px < 1) or (g.resolution_m is not None and not g.resolution_m > 0):
            raise RossConfigError(f"grid size_px={g.size_px}, resolution_m={g.resolution_m}; expected positive values")


def torch_device(name: str) -> torch.device:
    """``auto`` (CUDA when present, else CPU), ``cpu`` or ``cuda[:n]``; an error for CUDA without a device."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if not (name == "cpu" or name.startswith("cuda")):
        raise RossConfigError(f"device={name!r}; expected auto, cpu or cuda")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise RossConfigError(f"device={name}: no CUDA device is available")
    return torch.device(name)


@dataclass
class SequenceResult:
    """What one sequence's prediction wrote and found."""

    name: str
    folder: Path
    scans: int
    shares: dict[str, float]
    mean_confidence: float
    notices: list[str]


def predict(opts: PredictOptions) -> tuple[RadarModel, list[InputSequence], list[SequenceResult]]:
    """Run ``opts.ckpt`` on every sequence of ``opts.input`` and write ``opts.out`` (module docstring)."""
    model = load_radar_model(opts.ckpt, torch_device(opts.device))
    rec = model.inference
    grid = (opts.grid.size_px or int(rec["size_px"]), opts.grid.resolution_m or float(rec["resolution_m"]))
    out = Path(opts.out).expanduser()
    with ProgressBars(opts.progress) as bars, tempfile.TemporaryDirectory(prefix="ross-predict-") as work:
        seqs = open_inputs(opts.input, Path(work), grid=grid, png=opts.png, bag=opts.bag, frames=model.frames,
                           grid_given=opts.grid != GridOptions(), progress=bars.advance)
        _check_out(out, seqs)
        make_dir(out, "out")
        results = [_predict_sequence(model, seq, out / seq.name, opts, bars) for seq in seqs]
    return model, seqs, results


def _check_out(out: Path, seqs: list[InputSequence]) -> None:
    """Sequence names are distinct, and no ``out/<sequence>`` is a folder other than an earlier prediction's."""
    names = [s.name for s in seqs]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise RossDataError(f"input sequences {twice} are named twice; their outputs would share out/<sequence>")
    if out.exists() and not out.is_dir():
        raise RossDataError(f"{out}: out is an existing file, not a folder")
    for name in names:
        folder = out / name
        if folder.exists() and not (folder / MARKER).is_file():
            raise RossDataError(f"{folder} exists and is not a ross predict output (no {MARKER}); choose another out")


def _dataset(model: RadarModel, seq: InputSequence) -> RadarSegDataset:
    """The training's samples of ``seq``: its frames, first frames and normalisation (with the statistics)."""
    rec = model.inference
    return RadarSegDataset([seq.h5_path], frames=model.frames, remap=build_remap(model.class_names, rec["class_groups"]),
                           normalization=Normalization.from_config(rec["normalization"]),
                           first_frames=str(rec["first_frames"]))


def _predict_sequence(model: RadarModel, seq: InputSequence, folder: Path, opts: PredictOptions,
                      bars: ProgressBars) -> SequenceResult:
    ds = _dataset(model, seq)
    n, size = len(ds), ds.size_px
    classes = np.empty((n, size, size), dtype=np.uint8)
    confidence = np.empty((n, size, size), dtype=np.float16)
    scans = np.array([ds.locate(i)[1] for i in range(n)], dtype=np.int64)
    for lo in range(0, n, opts.batch_size):
        batch = torch.stack([ds[i]["image"] for i in range(lo, min(n, lo + opts.batch_size))])
        classes[lo:lo + len(batch)], confidence[lo:lo + len(batch)] = model.classify(batch)
        bars.advance(f"predict {seq.name}", len(batch), n)
    ds.close()
    names = model.class_names
    colours = class_colours(names, model.inference["class_groups"])
    counts = np.bincount(classes.ravel(), minlength=len(names))[:len(names)]
    shares = {k: float(c / max(1, classes.size)) for k, c in zip(names, counts)}
    with h5py.File(seq.h5_path, "r") as f:
        stamps = f["timestamp"][...][scans]
        try:
            with atomic_dir(folder) as tmp:
                np.savez_compressed(tmp / "classes.npz", classes=classes, confidence=confidence, timestamp_us=stamps,
                                    scan=scans, class_names=np.array(names), colours=colours)
                (tmp / "overlay").mkdir()
                frames = []
                gif_every = -(-n // opts.gif_max_frames)
                for i, t in enumerate(scans):
                    picture = class_overlay(f["radar"][int(t)], classes[i], colours, names)
                    write_png(tmp / "overlay" / f"{int(stamps[i])}.png", picture[..., ::-1])
                    if i % gif_every == 0:
                        frames.append(picture)
                    bars.advance(f"write {seq.name}", 1, n)
                write_gif(tmp / f"{seq.name}.gif", frames, opts.gif_fps)
                result = SequenceResult(seq.name, folder, n, shares, float(confidence.astype(np.float32).mean()),
                                        [notice.line() for notice in seq.notices])
                write_text(tmp / MARKER, json.dumps(_record(model, seq, result, size, ds.resolution_m), indent=2))
        except OSError as e:
            if e.errno in WRITE_ERRNOS:
                raise write_error(folder, e) from None
            raise
    return result


def _record(model: RadarModel, seq: InputSequence, result: SequenceResult, size_px: int,
            resolution_m: float) -> dict[str, Any]:
    """``predict.json`` of a sequence."""
    return {"sequence": seq.name, "checkpoint": str(model.path), "input": str(seq.source), "kind": seq.kind,
            "scans": result.scans, "grid": {"size_px": size_px, "resolution_m": resolution_m},
            "frames": model.frames, "poses": "file" if seq.has_poses else "identity",
            "classes": model.class_names, "shares": result.shares, "mean_confidence": result.mean_confidence,
            "files": {"classes": "classes.npz", "overlays": "overlay/<t_us>.png", "gif": f"{seq.name}.gif"},
            "notices": result.notices}
