"""``ross radar``: radar tools.

``ross radar cart INPUT... --out-dir DIR --resolution-m R --size-px N [--bin-resolution-m B]``
converts polar scans (``ross16`` 16-bit and ``oxford8`` 8-bit PNG layouts; INPUT files or
folders of ``*.png``) into 16-bit Cartesian PNGs on the DESIGN grid (forward up, left left),
with one cached :class:`~ross.sensors.navtech.PolarToCartesian` and the measured azimuths.
8-bit power is scaled by 257 so the output is always uint16 (0..65535).

Range-bin size: ``oxford8`` scans use their dataset's known width (3768 bins: 0.0432 m,
6848 bins: 0.04381 m), else ``--bin-resolution-m``; ``ross16`` scans use ``--bin-resolution-m``
or else ``radar.resolution_m`` of the ``calib.yaml`` in the scan's sequence folder (the parent
of ``radar/``), which also gives ``range_offset_m`` and ``encoder_size``.
Outputs are ``DIR/<input stem>.png``, each written to a temporary name and renamed.

``ross radar compare INPUT... --out FILE.png --resolution-m R --size-px N [--bin-resolution-m B]``
draws the scans side by side on the same Cartesian grid (same metres per pixel), each in its
own grey scale (its 1st to 99.9th percentile of the dB-linear power): e.g. a twin scan beside a
real Oxford or Boreas scan.
"""

from __future__ import annotations

import argparse
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ross.errors import RossDataError
from ross.fileio import make_dir, write_png
from ross.sensors.calib_yaml import read_calib
from ross.sensors.navtech import (
    DEFAULT_ENCODER_SIZE,
    KNOWN_RESOLUTIONS_M,
    OXFORD_META_COLS,
    PolarToCartesian,
    read_polar_png,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class PngInfo:
    """What a PNG's IHDR says: width, height, bit depth, colour type (0 = greyscale)."""

    width: int
    height: int
    bit_depth: int
    color_type: int


def png_info(path: Path) -> PngInfo:
    """Read a PNG's header without decoding it; a clear error when it is not a PNG."""
    if not path.is_file():
        raise RossDataError(f"{path}: polar scan not found")
    with open(path, "rb") as f:
        head = f.read(33)
    if len(head) < 33 or head[:8] != PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise RossDataError(f"{path}: not a PNG file")
    width, height, depth, ctype = struct.unpack(">IIBB", head[16:26])
    return PngInfo(width, height, depth, ctype)


@dataclass(frozen=True)
class _Job:
    path: Path
    resolution_m: float
    range_offset_m: float
    encoder_size: int


def _collect_inputs(inputs: list[str]) -> list[Path]:
    paths: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.suffix.lower() == ".png" and q.is_file())
            if not found:
                raise RossDataError(f"{p}: folder holds no .png polar scans")
            paths += found
        elif p.exists():
            paths.append(p)
        else:
            raise RossDataError(f"{p}: input not found (expected a polar scan PNG or a folder of them)")
    return paths


def _plan(paths: list[Path], bin_resolution_m: float | None) -> list[_Job]:
    """Check every input before anything is written; decide each scan's bin size."""
    calibs: dict[Path, tuple[float | None, float, int]] = {}
    jobs: list[_Job] = []
    stems: dict[str, Path] = {}
    for path in paths:
        if path.stem in stems:
            raise RossDataError(f"{path}: same output name {path.stem}.png as {stems[path.stem]}")
        stems[path.stem] = path
        info = png_info(path)
        if info.color_type != 0 or info.bit_depth not in (8, 16):
            raise RossDataError(f"{path}: unknown polar layout: expected a greyscale 8-bit (oxford8) or 16-bit "
                                f"(ross16) PNG, got bit depth {info.bit_depth}, colour type {info.color_type}")
        if info.bit_depth == 8:
            bins = info.width - OXFORD_META_COLS
            res = KNOWN_RESOLUTIONS_M.get(bins, bin_resolution_m)
            if bins <= 0 or res is None:
                raise RossDataError(f"{path}: 8-bit polar scan with {bins} bins of unknown size; pass --bin-resolution-m")
            jobs.append(_Job(path, float(res), 0.0, DEFAULT_ENCODER_SIZE))
            continue
        seq_dir = path.parent.parent if path.parent.name == "radar" else None
        calib_path = seq_dir / "calib.yaml" if seq_dir is not None else None
        res_c, offset, enc = None, 0.0, DEFAULT_ENCODER_SIZE
        if calib_path is not None and calib_path.is_file():
            if calib_path not in calibs:
                calibs[calib_path] = read_calib(calib_path).radar_params()
            res_c, offset, enc = calibs[calib_path]
            enc = DEFAULT_ENCODER_SIZE if enc is None else enc
        res = bin_resolution_m if bin_resolution_m is not None else res_c
        if res is None:
            raise RossDataError(f"{path}: 16-bit ross16 scan needs its bin size: pass --bin-resolution-m or keep it in "
                                "a sequence folder whose calib.yaml has radar.resolution_m")
        jobs.append(_Job(path, float(res), offset, enc))
    return jobs


def cart(inputs: list[str], out_dir: str | Path, resolution_m: float, size_px: int,
         bin_resolution_m: float | None = None) -> list[Path]:
    """Convert polar scans to 16-bit Cartesian PNGs in ``out_dir``; returns the written paths."""
    if resolution_m <= 0 or size_px <= 0:
        raise RossDataError(f"--resolution-m and --size-px must be positive, got {resolution_m}, {size_px}")
    if bin_resolution_m is not None and bin_resolution_m <= 0:
        raise RossDataError(f"--bin-resolution-m must be positive, got {bin_resolution_m}")
    jobs = _plan(_collect_inputs(inputs), bin_resolution_m)
    out = Path(out_dir)
    make_dir(out, "--out-dir")
    to_cart = PolarToCartesian(size_px, resolution_m)
    written: list[Path] = []
    for job in jobs:
        scan = read_polar_png(job.path, resolution_m=job.resolution_m, range_offset_m=job.range_offset_m,
                              encoder_size=job.encoder_size)
        power = scan.power.astype(np.uint16) * np.uint16(257) if scan.power.dtype == np.uint8 else scan.power
        target = out / f"{job.path.stem}.png"
        write_png(target, to_cart(scan, power=power))
        written.append(target)
    return written


def compare(inputs: list[str], out: str | Path, resolution_m: float, size_px: int,
            bin_resolution_m: float | None = None) -> Path:
    """One PNG with the scans of ``inputs`` side by side on the same grid; returns its path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ross.analysis.plots import save_png  # matplotlib only when drawing

    if resolution_m <= 0 or size_px <= 0:
        raise RossDataError(f"--resolution-m and --size-px must be positive, got {resolution_m}, {size_px}")
    jobs = _plan(_collect_inputs(inputs), bin_resolution_m)
    to_cart = PolarToCartesian(size_px, resolution_m)
    fig = Figure(figsize=(4.2 * len(jobs), 4.6), dpi=110)
    FigureCanvasAgg(fig)
    half = size_px * resolution_m / 2
    for i, job in enumerate(jobs):
        scan = read_polar_png(job.path, resolution_m=job.resolution_m, range_offset_m=job.range_offset_m,
                              encoder_size=job.encoder_size)
        img = to_cart(scan, power=scan.power.astype(np.float32))
        inside = img[img > 0]
        lo, hi = np.percentile(inside, [1, 99.9]) if inside.size else (0.0, 1.0)
        ax = fig.add_subplot(1, len(jobs), i + 1)
        ax.imshow(img, cmap="gray", vmin=lo, vmax=max(hi, lo + 1), extent=(half, -half, -half, half))
        ax.set_title(f"{job.path.parent.parent.name}/{job.path.name}"[-42:], fontsize=8)
        ax.set_xlabel("y (m, left)")
        ax.set_ylabel("x (m, forward)")
    fig.tight_layout()
    return save_png(fig, out)


def main(argv: list[str]) -> int:
    """Entry point of ``ross radar``."""
    parser = argparse.ArgumentParser(prog="ross radar", description="Radar tools.")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND")
    sub.required = True
    p = sub.add_parser("cart", help="polar scans (ross16 / oxford8 PNGs) -> 16-bit Cartesian PNGs on the DESIGN grid",
                       description=__doc__.split("\n\n", 2)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="polar scan PNG files or folders of them")
    p.add_argument("--out-dir", required=True, help="output folder")
    p.add_argument("--resolution-m", type=float, required=True, help="Cartesian pixel size (m)")
    p.add_argument("--size-px", type=int, required=True, help="Cartesian image side (pixels)")
    p.add_argument("--bin-resolution-m", type=float, default=None,
                   help="range-bin size (m) of 16-bit scans (default: calib.yaml of their sequence folder)")
    c = sub.add_parser("compare", help="scans side by side on the same Cartesian grid, one PNG")
    c.add_argument("inputs", nargs="+", metavar="INPUT", help="polar scan PNG files or folders of them")
    c.add_argument("--out", required=True, help="output PNG")
    c.add_argument("--resolution-m", type=float, required=True, help="Cartesian pixel size (m)")
    c.add_argument("--size-px", type=int, required=True, help="Cartesian image side (pixels)")
    c.add_argument("--bin-resolution-m", type=float, default=None, help="range-bin size (m) of 16-bit scans")
    args = parser.parse_args(argv)
    if args.command == "compare":
        print(f"wrote {compare(args.inputs, args.out, args.resolution_m, args.size_px, args.bin_resolution_m)}")
    elif args.command == "cart":
        written = cart(args.inputs, args.out_dir, args.resolution_m, args.size_px, args.bin_resolution_m)
        print(f"wrote {len(written)} Cartesian PNG{'s' if len(written) != 1 else ''} to {args.out_dir}")
    return 0
