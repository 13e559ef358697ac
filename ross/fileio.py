"""Small file helpers: writes that never leave a half-written file, and YAML read with libyaml's
C loader when present (~10x faster than pure Python)."""

from __future__ import annotations

import fcntl
import os
import re
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from ross.errors import RossDataError

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix, hidden) to write to: renamed to ``path``
    when the block ends without error, removed otherwise."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """A temporary folder beside ``path`` (hidden) to fill: it replaces ``path`` (an earlier folder of that
    name is removed) when the block ends without error, and is removed otherwise."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        yield tmp
        if path.exists():
            old = path.with_name(f".{path.name}.{os.getpid()}.old")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


#: the names :func:`atomic_path` (``.<stem>.<pid>.tmp<suffix>``), :func:`atomic_dir` and the bag
#: writer (folders ``.<name>.<pid>.tmp``) and the HDF5 writer (``.<name>.<pid>.tmp``) give their temporaries
TEMPORARY = re.compile(r"^\..+\.\d+\.tmp(\.[^.]+)?$")


def remove_temporaries(folder: str | Path, recursive: bool = False, of: str | None = None) -> list[Path]:
    """Delete the temporary files and folders of atomic writes in ``folder`` (a killed run's
    leftovers: call it while holding the folder's lock), or only those of the file named ``of``
    (while holding that file's lock); returns them."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found = [p for p in (folder.rglob(".*") if recursive else folder.glob(".*"))
             if TEMPORARY.match(p.name) and (of is None or p.name.startswith(f".{of}."))]
    for p in found:
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
    return found


@contextmanager
def folder_lock(folder: str | Path, name: str, who: str, *, shared: bool = False) -> Iterator[None]:
    """An advisory lock on ``folder`` (the file ``<folder>/<name>``, created with the folder): a
    second run on the same folder waits, saying so, then finds the first one's work done.
    ``shared``: many holders at once (the jobs of a fan-out, each with its own exclusive lock
    besides), none while an exclusive holder has it. The lock dies with its process (a SIGKILL
    releases it)."""
    folder = make_dir(folder, "out_dir")
    mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
    with open(folder / name, "a") as f:
        try:
            fcntl.flock(f, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            print(f"{who}: waiting for another run to finish with {folder} (lock {folder / name})", flush=True)
            fcntl.flock(f, mode)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically, creating its folder."""
    path = Path(path)
    make_dir(path.parent, "folder")
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write ``image`` (uint8 / uint16, 1 or 3 channels) as a PNG atomically; a failed encode
    raises :class:`RossDataError`."""
    with atomic_path(path) as tmp:
        try:
            ok = cv2.imwrite(str(tmp), np.ascontiguousarray(image))
        except cv2.error as e:
            raise RossDataError(f"{path}: could not write PNG ({str(e).strip().splitlines()[-1]})") from None
        if not ok:
            raise RossDataError(f"{path}: could not write PNG")


def write_gif(path: str | Path, frames: list[np.ndarray], fps: float) -> None:
    """Write ``frames`` (each ``(H, W, 3) uint8`` RGB, one size) as an animated GIF that loops, at ``fps``
    frames per second, atomically (Pillow, which matplotlib already needs)."""
    from PIL import Image

    if not frames:
        raise RossDataError(f"{path}: an animated GIF needs at least one frame")
    images = [Image.fromarray(np.ascontiguousarray(f)) for f in frames]
    with atomic_path(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=max(20, round(1000.0 / fps)), loop=0)


def read_yaml(path: str | Path) -> Any:
    """The document of ``path`` (``None`` when empty); invalid YAML raises :class:`RossDataError`."""
    try:
        with open(path) as f:
            return yaml.load(f, Loader=_Loader)
    except yaml.YAMLError as e:
        raise RossDataError(f"{path}: not valid YAML ({e})") from None


def write_yaml(path: Path, data: dict[str, Any]) -> None:
    """Write YAML atomically (temporary name, then rename)."""
    write_text(path, yaml.safe_dump(data, sort_keys=False))


def make_dir(path: str | Path, what: str = "output folder") -> Path:
    """Create the folder ``path`` and its parents; returns it.

    An existing file at ``path`` (or at one of its parents) is a :class:`RossDataError` naming it,
    not a ``FileExistsError`` traceback.
    """
    path = Path(path)
    for p in (path, *path.parents):
        if p.exists() and not p.is_dir():
            if p == path:
                raise RossDataError(f"{path}: {what} is an existing file, not a folder")
            raise RossDataError(f"{path}: {what} cannot be created: {p} is an existing file, not a folder")
    path.mkdir(parents=True, exist_ok=True)
    return path


def require_dir(path: str | Path, what: str = "folder") -> Path:
    """``path`` when it is an existing folder; else a :class:`RossDataError` saying what it is."""
    path = Path(path)
    if not path.exists():
        raise RossDataError(f"{path}: {what} not found")
    if not path.is_dir():
        raise RossDataError(f"{path}: {what} is a file, not a folder")
    return path


def stamped_files(folder: Path, suffix: str) -> tuple[np.ndarray, list[Path], list[str]]:
    """The files ``<digits><suffix>`` of ``folder`` in stamp order: ``(stamps (N,) int64, paths, ignored)``.

    A file's stamp is its name's number and its path the name as found, so zero-padded names
    (``000104.bin``) and unpadded ones (``104.bin``) are both read; two names of the same number
    (``0104.bin`` and ``104.bin``) are an error. ``ignored`` names the files with ``suffix`` whose
    stem is not a number (the caller reports them). A missing folder has no files.
    """
    if not folder.is_dir():
        return np.zeros(0, dtype=np.int64), [], []
    found: dict[int, Path] = {}
    ignored: list[str] = []
    for p in folder.iterdir():
        if not p.name.endswith(suffix) or not p.is_file():
            continue
        stem = p.name[: -len(suffix)]
        if not (stem.isascii() and stem.isdigit()):
            ignored.append(p.name)
            continue
        stamp = int(stem)
        if stamp in found:
            a, b = sorted([found[stamp].name, p.name])
            raise RossDataError(f"{folder}: {a} and {b} are the same stamp {stamp}; keep one")
        found[stamp] = p
    stamps = sorted(found)
    return np.array(stamps, dtype=np.int64), [found[s] for s in stamps], sorted(ignored)


def list_stamps(folder: Path, suffix: str) -> np.ndarray:
    """Sorted int64 stamps of the files ``<stamp><suffix>`` in ``folder`` (none if it is missing)."""
    if not folder.is_dir():
        return np.zeros(0, dtype=np.int64)
    names = [p.name[: -len(suffix)] for p in folder.iterdir() if p.name.endswith(suffix)]
    return np.array(sorted(int(n) for n in names if n.isdigit()), dtype=np.int64)
