"""``ross lidar-label raw_dir=DIR ckpt=FILE [out_subdir=...] [batch_size=N] [device=cpu]``: LIDAR labels
from a trained checkpoint.

Hydra overrides of ``conf/lidar_label.yaml``. Every ``lidar/*.bin`` sweep of the sequence folder
``raw_dir`` (or of each sequence folder inside it) is labelled by the checkpoint
(:func:`ross.models.lidar_inference.load_point_labeller`) and written as
``<seq>/<out_subdir>/<stem>.label``: uint32 RELLIS-3D ids, one per point of the ``.bin``, each file
written atomically (a killed run leaves whole files only; rerunning overwrites them).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from ross.errors import RossConfigError, RossDataError
from ross.fileio import atomic_path, make_dir
from ross.sensors.lidar import read_bin, write_label

USAGE = "usage: ross lidar-label raw_dir=DIR ckpt=FILE [out_subdir=NAME] [batch_size=N] [device=cpu]"


def find_sweeps(raw_dir: Path) -> dict[Path, list[Path]]:
    """Sequence folder -> its sorted ``lidar/*.bin`` sweeps: ``raw_dir`` itself or the folders in it."""
    if not raw_dir.is_dir():
        raise RossDataError(f"raw_dir={raw_dir}: folder not found")
    seqs = [raw_dir] if (raw_dir / "lidar").is_dir() else sorted(p for p in raw_dir.iterdir() if (p / "lidar").is_dir())
    sweeps = {s: sorted((s / "lidar").glob("*.bin")) for s in seqs}
    if not any(sweeps.values()):
        raise RossDataError(f"raw_dir={raw_dir}: no LIDAR sweeps (expected {raw_dir}/lidar/*.bin "
                            f"or {raw_dir}/<sequence>/lidar/*.bin)")
    return {s: files for s, files in sweeps.items() if files}


def check_subdir(name: str) -> str:
    """``out_subdir`` as a plain relative folder name (no absolute path, no ``..``)."""
    path = Path(str(name))
    if not str(name) or path.is_absolute() or ".." in path.parts or path.parts[:1] == ("lidar",):
        raise RossConfigError(f"out_subdir={name!r}: expected a folder name inside each sequence (not lidar/)")
    return str(path)


def label_recording(raw_dir: Path, labeller, out_subdir: str = "lidar_labels_model", batch_size: int = 4,
                    progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """Label every sweep under ``raw_dir`` with ``labeller``
    (a :class:`~ross.models.lidar_inference.CheckpointLabeller`),
    ``batch_size`` sweeps per pass; returns the ``.label`` files written."""
    out_subdir = check_subdir(out_subdir)
    jobs = [(seq, b) for seq, files in find_sweeps(raw_dir).items() for b in files]
    written: list[Path] = []
    for start in range(0, len(jobs), int(batch_size)):
        chunk = jobs[start:start + int(batch_size)]
        for (seq, b), ids in zip(chunk, labeller.label_sweeps([read_bin(b) for _, b in chunk])):
            out = seq / out_subdir / f"{b.stem}.label"
            make_dir(out.parent, "out_subdir")
            with atomic_path(out) as tmp:
                write_label(tmp, ids)
            written.append(out)
        if progress is not None:
            progress(len(written), len(jobs))
    return written


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ross lidar-label`` (a RossError propagates to ross.cli: one line, exit 2)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    from ross.config import compose_command

    cfg = compose_command("lidar_label", argv, USAGE.removeprefix("usage: "))
    raw_dir, ckpt = Path(str(cfg.raw_dir)).expanduser(), str(cfg.ckpt)
    try:
        out_subdir, batch_size = str(cfg.out_subdir), int(cfg.batch_size)
    except ValueError as e:
        raise RossConfigError(f"ross lidar-label {' '.join(argv)}: {e} ({USAGE})") from None
    check_subdir(out_subdir)
    find_sweeps(raw_dir)  # a bad raw_dir fails before the checkpoint is loaded
    from ross.models.lidar_inference import load_point_labeller
    from ross.progress import bar_callback

    threads = None if cfg.get("threads") is None else int(cfg.threads)
    labeller = load_point_labeller(ckpt, batch_size=batch_size, device=str(cfg.device), threads=threads)
    bar = bar_callback("lidar-label sweeps") if bool(cfg.progress) else None
    written = label_recording(raw_dir, labeller, out_subdir, batch_size, progress=bar)
    seqs = sorted({p.parent.parent.name for p in written})
    print(f"ross lidar-label: wrote {len(written)} .label files into <sequence>/{out_subdir}/ "
          f"of {len(seqs)} sequence(s) under {raw_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
