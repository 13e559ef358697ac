"""Where a dataset's LIDAR sweeps and labels lie: one reader per on-disk layout, in :data:`LAYOUTS`.

* ``rellis3d``: ``ROOT/<seq>/os1_cloud_node_kitti_bin/NNNNNN.bin`` and
  ``ROOT/<seq>/os1_cloud_node_semantickitti_label_id/NNNNNN.label``; RELLIS-3D's split files
  ``pt_train.lst`` / ``pt_val.lst`` / ``pt_test.lst`` list ``<bin> <label>`` paths relative to ROOT
  (the default splits).
* ``semantickitti``: ``ROOT/sequences/<seq>/velodyne/*.bin`` and ``.../labels/*.label``.
* ``twin``: the digital twin's sequence folders ``ROOT/seq_XX/lidar/*.bin`` and
  ``lidar_labels/*.label`` (complete ones only: with ``meta.yaml``); each scan carries the
  exact beam geometry from the sequence's ``calib.yaml``. Default splits: ``ROOT/splits.yaml``
  (written by ``ross sim``), else the first ``sequences.train`` sequences of ``meta.yaml``.

A split is given as a list of sequence names or as the name of a list file (relative to ROOT)
whose lines are ``<bin> [<label>]``; a missing label column is the layout's label path.
Adding a layout is one :class:`FolderLayout` (or subclass) entry in :data:`LAYOUTS`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ross.datasets.lidar.beams import BeamSpec
from ross.errors import RossConfigError, RossDataError
from ross.fileio import read_yaml
from ross.sensors.calib_yaml import read_calib
from ross.sensors.twin_folder import META


@dataclass(frozen=True)
class SweepFile:
    """One labelled sweep: its ``.bin`` and ``.label`` paths, sequence name, and beam geometry if known."""

    points: Path
    labels: Path
    sequence: str
    sensor: BeamSpec | None = None


@dataclass(frozen=True)
class FolderLayout:
    """Sequences ``ROOT/<sequences_dir>/<seq>/`` holding ``<points_dir>/*.bin`` and ``<labels_dir>/*.label``."""

    sequences_dir: str
    points_dir: str
    labels_dir: str
    #: (split, list file under ROOT) used when the config gives no splits and the file exists
    split_lists: tuple[tuple[str, str], ...] = ()

    def sequence_dir(self, root: Path, name: str) -> Path:
        return Path(root) / self.sequences_dir / name

    def sequence_names(self, root: Path) -> list[str]:
        """Sorted names of the sequences under ``root`` (folders holding ``points_dir``)."""
        base = Path(root) / self.sequences_dir
        return sorted(p.name for p in base.iterdir() if (p / self.points_dir).is_dir()) if base.is_dir() else []

    def sensor(self, seq_dir: Path) -> BeamSpec | None:
        """Beam geometry of a sequence's scans; None when the layout does not record it."""
        return None

    def label_path(self, points: Path) -> Path:
        """The ``.label`` file of a ``.bin`` sweep (same stem, in ``labels_dir``)."""
        return points.parent.parent / self.labels_dir / f"{points.stem}.label"

    def sweeps(self, root: Path, name: str) -> list[SweepFile]:
        """Every sweep of sequence ``name``, sorted by file name; a missing folder is an error."""
        seq_dir = self.sequence_dir(root, name)
        folder = seq_dir / self.points_dir
        if not folder.is_dir():
            raise RossDataError(f"{folder}: LIDAR folder of sequence {name!r} not found")
        sensor = self.sensor(seq_dir)
        return [SweepFile(p, self.label_path(p), name, sensor) for p in sorted(folder.glob("*.bin"))]

    def default_splits(self, root: Path) -> dict[str, str | list[str]]:
        """List file or sequence names per split when the config gives none (the layout's list files)."""
        found: dict[str, str | list[str]] = {k: f for k, f in self.split_lists if (Path(root) / f).is_file()}
        if not found:
            raise RossConfigError(f"{root}: give the splits (lists of sequence names or list files)")
        return found


@dataclass(frozen=True)
class TwinLayout(FolderLayout):
    """The digital twin's sequence folders (``ross.sensors.twin_folder``)."""

    sequences_dir: str = ""
    points_dir: str = "lidar"
    labels_dir: str = "lidar_labels"

    def sequence_names(self, root: Path) -> list[str]:
        return [n for n in super().sequence_names(root) if (Path(root) / n / META).is_file()]

    def sensor(self, seq_dir: Path) -> BeamSpec | None:
        lidar = read_calib(seq_dir / "calib.yaml").lidar
        try:
            return BeamSpec(beams=int(lidar["beams"]), fov_deg=float(lidar["fov_deg"]), order="row_major")
        except (KeyError, TypeError, ValueError):
            raise RossDataError(f"{seq_dir / 'calib.yaml'}: lidar needs beams and fov_deg") from None

    def default_splits(self, root: Path) -> dict[str, str | list[str]]:
        root = Path(root)
        if (root / "splits.yaml").is_file():
            data = read_yaml(root / "splits.yaml") or {}
            if not isinstance(data, dict):
                raise RossDataError(f"{root / 'splits.yaml'}: expected a mapping split -> sequence names")
            return {str(k): [str(n) for n in v] for k, v in data.items() if v}
        names = self.sequence_names(root)
        if not names:
            raise RossDataError(
                f"{root}: no complete twin sequence folders (seq_XX/ with {META}); make them with `ross sim`")
        meta = read_yaml(root / names[0] / META) or {}
        try:
            n_train = int(meta["config"]["sequences"]["train"])
        except (KeyError, TypeError, ValueError):
            raise RossDataError(f"{root / names[0] / META}: no config.sequences.train; give the splits") from None
        return {"train": names[:n_train], "val": names[n_train:]}


LAYOUTS: dict[str, FolderLayout] = {
    "rellis3d": FolderLayout("", "os1_cloud_node_kitti_bin", "os1_cloud_node_semantickitti_label_id",
                             (("train", "pt_train.lst"), ("val", "pt_val.lst"), ("test", "pt_test.lst"))),
    "semantickitti": FolderLayout("sequences", "velodyne", "labels"),
    "twin": TwinLayout(),
}


def get_layout(name: str) -> FolderLayout:
    """The registered layout ``name``; a clear error for an unknown one."""
    try:
        return LAYOUTS[name]
    except KeyError:
        raise RossConfigError(f"unknown lidar layout {name!r}; known: {', '.join(LAYOUTS)}") from None


def read_list_file(layout: FolderLayout, root: Path, path: Path) -> list[SweepFile]:
    """Scans of a list file: lines ``<bin> [<label>]``, relative to ``root`` (blank and ``#`` lines skipped)."""
    if not path.is_file():
        raise RossDataError(f"{path}: split list file not found")
    out: list[SweepFile] = []
    sensors: dict[Path, BeamSpec | None] = {}
    for no, line in enumerate(path.read_text().splitlines(), 1):
        cols = line.split("#", 1)[0].split()
        if not cols:
            continue
        if len(cols) > 2:
            raise RossDataError(f"{path}:{no}: expected `<bin> [<label>]`, got {line!r}")
        points = root / cols[0]
        labels = root / cols[1] if len(cols) == 2 else layout.label_path(points)
        seq_dir = points.parent.parent
        if seq_dir not in sensors:
            sensors[seq_dir] = layout.sensor(seq_dir)
        out.append(SweepFile(points, labels, seq_dir.name, sensors[seq_dir]))
    return out


def split_sweeps(layout: FolderLayout, root: str | Path, spec: str | Sequence[str]) -> list[SweepFile]:
    """Scans of one split: ``spec`` is a list file name (str, relative to ``root``) or sequence names."""
    root = Path(root)
    if not root.is_dir():
        raise RossDataError(f"{root}: lidar data root not found")
    if isinstance(spec, (str, Path)):
        path = Path(spec) if Path(spec).is_absolute() else root / spec
        scans = read_list_file(layout, root, path)
        where = str(path)
    else:
        scans = [s for name in spec for s in layout.sweeps(root, str(name))]
        where = f"{root}: sequences {list(spec)}"
    if not scans:
        raise RossDataError(f"{where}: no LIDAR scans")
    return scans
