"""What ``ross predict`` reads: every kind of input as sequences in the training format (DESIGN §4).

| kind | the path | poses (ch3's warp) |
|---|---|---|
| ``h5`` | a ``<sequence>.h5`` training file, or a folder of them | the file's ``/pose`` |
| ``png`` | a folder of Navtech polar PNGs (any layout of :mod:`ross.sensors.navtech_png`), a sequence folder holding ``radar/``, or a folder of such sequence folders (a twin or ``source=folder`` recording) | none: identity |
| ``bag`` | a ROS 2 bag folder (``metadata.yaml``), a ROS 1 ``.bag``, or a folder of bags (read as ``ross labels source=rosbag`` reads them) | none: identity |

An HDF5 file is used as it is. A PNG folder (one sequence, named after the folder, or after the
folder above ``radar/``) or a bag is turned into a temporary HDF5 file in ``workdir``: each scan
through label generation's :class:`~ross.datasets.labelgen.radar_image.RadarImager` (the same polar
→ Cartesian resampling as the training files: 8-bit power stays 0..255; no motion compensation, as
there is no trajectory), labels void and not valid, pose identity. So every kind is read by
:class:`~ross.datasets.radarseg.RadarSegDataset`, the training's own frame stacking, warp and
normalisation. Without poses a multi-frame (ch3) model gets its earlier scans unwarped (identity
warps): a notice says so. A PNG folder's scans are ordered by their file names' stamps
(``<t_us>.png``; else by name) and must be in time order. A PNG folder's ``calib.yaml`` (beside
``radar/``) gives the bin size, range offset and encoder size when present.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from ross.datasets.h5format import SequenceWriter, validate_sequence_file
from ross.datasets.labelgen.radar_image import RadarImager, checked_radar_scans
from ross.errors import RossConfigError, RossDataError
from ross.fileio import stamped_files
from ross.notices import Notice, few
from ross.sensors.calib_yaml import read_calib
from ross.sensors.navtech import PolarScan
from ross.sensors.navtech_png import LayoutChoice, group_choices, read_navtech_png

KINDS = ("h5", "png", "bag")
#: how the PNG options are spelled in messages (``ross predict png.layout=...``)
PNG_OPTION_NAMES = {"layout": "png.layout", "bin_resolution_m": "png.bin_resolution_m",
                    "encoder_size": "png.encoder_size"}
WHAT_IS_READ = ("an HDF5 sequence file (<sequence>.h5) or a folder of them, a folder of Navtech polar PNGs "
                "(or a sequence folder with radar/, or a folder of those), or a ROS bag (a ROS 2 bag folder with "
                "metadata.yaml, a .bag file, or a folder of bags)")

Progress = Callable[[str, int, "int | None"], None]


@dataclass(frozen=True)
class PngOptions:
    """``png.*`` of conf/predict/predict.yaml (as ``ross labels source=folder``'s options)."""

    layout: Literal["auto", "ross16", "oxford", "boreas", "radiate"] = "auto"
    bin_resolution_m: float | None = None
    encoder_size: int | None = None


@dataclass(frozen=True)
class BagOptions:
    """``bag.*`` of conf/predict/predict.yaml (as ``ross labels source=rosbag``'s options)."""

    radar_topic: str = "/navtech/fft_data"
    calib: str | None = None
    resolution_m: float | None = None


@dataclass
class InputSequence:
    """One sequence to predict: its HDF5 file (the input itself, or the converted scans) and what was assumed."""

    name: str
    kind: str
    source: Path
    h5_path: Path
    num_scans: int
    has_poses: bool
    notices: list[Notice] = field(default_factory=list)


def _bag_paths(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if (p.is_dir() and (p / "metadata.yaml").is_file())
                  or (p.is_file() and p.suffix == ".bag"))


def _has_pngs(folder: Path) -> bool:
    return folder.is_dir() and any(p.suffix.lower() == ".png" and p.is_file() for p in folder.iterdir())


def _png_folder(path: Path) -> Path | None:
    """The folder of PNG scans of ``path`` (its ``radar/``, or itself), or None."""
    return next((f for f in (path / "radar", path) if _has_pngs(f)), None)


def _png_sequences(path: Path) -> list[Path]:
    """The PNG scan folders of one sequence at ``path``, or of each sequence folder in it (those with ``radar/``)."""
    own = _png_folder(path)
    if own is not None:
        return [own]
    return sorted(p / "radar" for p in path.iterdir() if _has_pngs(p / "radar"))


def detect_kind(path: Path) -> str:
    """The kind of input at ``path`` (see the module docstring); :class:`RossDataError` naming it otherwise."""
    if not path.exists():
        raise RossDataError(f"{path}: input not found (expected {WHAT_IS_READ})")
    if path.is_file():
        if path.suffix == ".h5":
            return "h5"
        if path.suffix == ".bag":
            return "bag"
    elif (path / "metadata.yaml").is_file():
        return "bag"
    elif any(p.suffix == ".h5" and not p.name.startswith(".") for p in path.iterdir()):
        return "h5"
    elif _png_sequences(path):
        return "png"
    elif _bag_paths(path):
        return "bag"
    raise RossDataError(f"{path}: not an input ross predict reads; expected {WHAT_IS_READ}")


def open_inputs(path: str | Path, workdir: Path, *, grid: tuple[int, float], png: PngOptions, bag: BagOptions,
                grid_given: bool, frames: int, progress: Progress | None = None) -> list[InputSequence]:
    """Every sequence of the input at ``path``, checked and (PNG, bag) converted into ``workdir``.

    ``grid`` ``(size_px, resolution_m)`` is the Cartesian grid of converted scans; ``grid_given``
    says it was asked for (an HDF5 input has its own grid: asking for another is an error; one that
    differs from ``grid``, then the model's, gets a notice).
    ``frames``: the model's scans per sample (a notice for ch3 without poses).
    """
    path = Path(path).expanduser()
    kind = detect_kind(path)
    report = progress or (lambda bar, n, total: None)
    if kind == "h5":
        if grid_given:
            raise RossConfigError(f"grid.size_px / grid.resolution_m apply to PNG and bag inputs; {path} is HDF5, "
                                  "whose files have their own grid (drop the grid.* overrides)")
        files = [path] if path.is_file() else sorted(p for p in path.glob("*.h5") if not p.name.startswith("."))
        return [_hdf5_sequence(p, grid) for p in files]
    imager = RadarImager(*grid, motion_compensation=False)
    if kind == "png":
        seqs = [_convert_png_folder(folder, workdir, imager, png, report) for folder in _png_sequences(path)]
    else:
        seqs = [_convert_bag(p, workdir, imager, bag, report) for p in _bags(path)]
    if frames > 1:
        for s in seqs:
            s.notices.append(Notice("fell back for", s.num_scans, "radar scans",
                                    f"no poses in a {s.kind} input: the model's {frames - 1} earlier scans are "
                                    "stacked unwarped (identity poses), where training warped them by odometry"))
    return seqs


def _hdf5_sequence(path: Path, grid: tuple[int, float]) -> InputSequence:
    """A training file as it is; a notice when its grid is not the model's (``grid``)."""
    info = validate_sequence_file(path)
    seq = InputSequence(path.stem, "h5", path, path, info.num_scans, True)
    if (info.size_px, info.resolution_m) != grid:
        seq.notices.append(Notice("read", info.num_scans, "radar scans", f"on the file's grid, {info.size_px} px at "
                                  f"{info.resolution_m:g} m; the model was trained on {grid[0]} px at {grid[1]:g} m"))
    return seq


def _bags(path: Path) -> list[Path]:
    if path.is_file() or (path / "metadata.yaml").is_file():
        return [path]
    return _bag_paths(path)


def _write(out: Path, name: str, imager: RadarImager, scans: Iterable[tuple[PolarScan, str]], source: Path,
           report: Progress, total: int | None) -> int:
    """The scans as ``out`` (training format, labels void, poses identity); returns their count."""
    last: tuple[int, str] | None = None
    zeros = np.zeros((imager.size_px, imager.size_px), dtype=np.uint8)
    with SequenceWriter(out, sequence=name, size_px=imager.size_px, resolution_m=imager.resolution_m,
                        config={"predict_input": str(source)}) as writer:
        for scan, where in scans:
            if last is not None and scan.stamp_us <= last[0]:
                raise RossDataError(f"{where}: scan time {scan.stamp_us} us is not after {last[0]} us of {last[1]}; "
                                    "the scans of a sequence must be in time order")
            writer.append(radar=imager(scan), label=zeros, valid=zeros.astype(bool), pose=np.eye(4),
                          timestamp_us=scan.stamp_us)
            last = (scan.stamp_us, where)
            report(f"read {name}", 1, total)
        if writer.count == 0:
            raise RossDataError(f"{source}: no complete radar scan to predict")
        return writer.count


def _convert_png_folder(folder: Path, workdir: Path, imager: RadarImager, o: PngOptions,
                        report: Progress) -> InputSequence:
    seq_dir = folder.parent if folder.name == "radar" else folder
    name = seq_dir.name
    calib = seq_dir / "calib.yaml"
    res, offset, enc = read_calib(calib).radar_params() if calib.is_file() else (None, 0.0, None)
    stamps, files, _ = stamped_files(folder, ".png")
    named = set(files)
    files += sorted(p for p in folder.iterdir() if p.suffix.lower() == ".png" and p.is_file() and p not in named)
    choices: list[LayoutChoice] = []

    def scans() -> Iterable[tuple[PolarScan, str]]:
        for p in files:
            scan, choice = read_navtech_png(p, layout=o.layout, bin_resolution_m=o.bin_resolution_m,
                                            encoder_size=o.encoder_size, calib_resolution_m=res,
                                            calib_encoder_size=enc, range_offset_m=offset, names=PNG_OPTION_NAMES)
            choices.append(choice)
            yield scan, str(p)

    count = _write(workdir / f"{name}.h5", name, imager, scans(), folder, report, len(files))
    notices = [Notice("read", n, "radar scans", line, of=len(files)) for n, line in group_choices(choices)]
    if len(files) > len(stamps):
        notices.append(Notice("read", len(files) - len(stamps), "radar scans", "names are not <t_us>.png: ordered by "
                              f"name after the stamped ones ({few(sorted(p.name for p in files if p not in named))})",
                              of=len(files)))
    return InputSequence(name, "png", folder, workdir / f"{name}.h5", count, False, notices)


def _convert_bag(path: Path, workdir: Path, imager: RadarImager, o: BagOptions, report: Progress) -> InputSequence:
    from ross.datasets.sources.rosbag import BagRecording
    from ross.sensors.bag_types import BagTopics

    rec = BagRecording(path, topics=BagTopics(lidar=None, imu=None, radar=o.radar_topic), calib=o.calib,
                       resolution_m=o.resolution_m)
    scans = ((scan, f"{path}: radar scan {scan.stamp_us} us") for scan in checked_radar_scans(rec))
    count = _write(workdir / f"{rec.name}.h5", rec.name, imager, scans, path, report, None)
    return InputSequence(rec.name, "bag", path, workdir / f"{rec.name}.h5", count, False, rec.notices())
