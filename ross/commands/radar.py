"""``ross radar``: radar tools.

``ross radar cart INPUT... --out-dir DIR --resolution-m R --size-px N [--layout L] [--bin-resolution-m B]
[--encoder-size E]`` converts polar scans (Navtech PNGs of the ``ross16``, ``oxford``, ``boreas`` and
``radiate`` layouts, recognised by their content: :mod:`ross.sensors.navtech_png`; INPUT files or
folders of ``*.png``) into 16-bit Cartesian PNGs on the DESIGN grid (forward up, left left), with
one cached :class:`~ross.sensors.navtech.PolarToCartesian` and the measured azimuths.
8-bit power is scaled by 257 so the output is always uint16 (0..65535).

Layout, range-bin size and encoder size: ``--layout``, ``--bin-resolution-m`` and ``--encoder-size``
always win; then the ``calib.yaml`` of the scan's sequence folder (the parent of ``radar/``:
``radar.resolution_m``, ``range_offset_m``, ``encoder_size``), which must agree with a layout's known
bin size (Oxford 3768 bins: 0.0432 m, Boreas 6848 bins: 0.04381 m, RADIATE 0.175 m); then the
layout's own. What was used, and why, is printed per group of scans read alike.
Outputs are ``DIR/<input stem>.png``, each written to a temporary name and renamed.

``ross radar compare INPUT... --out FILE.png --resolution-m R --size-px N [same options]``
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
from ross.sensors.navtech import PolarScan, PolarToCartesian
from ross.sensors.navtech_png import FLAG_NAMES, LAYOUTS, LayoutChoice, group_choices, read_navtech_png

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
class ReadOptions:
    """What the command line says about the scans (each wins when given)."""

    layout: str = "auto"
    bin_resolution_m: float | None = None
    encoder_size: int | None = None


@dataclass(frozen=True)
class _Job:
    path: Path
    calib: tuple[float | None, float, int | None]  # the sequence calib.yaml's radar values, or Nones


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


def _read(job: _Job, opts: ReadOptions) -> tuple[PolarScan, LayoutChoice]:
    """The scan of a job; a RADIATE scan (no times in the image, none needed here) gets its file
    name's stamp when it is one, else 0."""
    res, offset, enc = job.calib
    stem = job.path.stem
    return read_navtech_png(job.path, layout=opts.layout, bin_resolution_m=opts.bin_resolution_m,
                            encoder_size=opts.encoder_size, calib_resolution_m=res, calib_encoder_size=enc,
                            range_offset_m=offset, stamp_us=int(stem) if stem.isdigit() else 0, names=FLAG_NAMES)


def _plan(paths: list[Path], opts: ReadOptions) -> list[_Job]:
    """Check every input before anything is written (each scan is read once); print how each
    group of scans is read: layout, bin size and encoder size, and where each came from."""
    calibs: dict[Path, tuple[float | None, float, int | None]] = {}
    jobs: list[_Job] = []
    stems: dict[str, Path] = {}
    how: list[LayoutChoice] = []
    for path in paths:
        if path.stem in stems:
            raise RossDataError(f"{path}: same output name {path.stem}.png as {stems[path.stem]}")
        stems[path.stem] = path
        png_info(path)  # not a PNG: one clear error before decoding
        seq_dir = path.parent.parent if path.parent.name == "radar" else None
        calib_path = seq_dir / "calib.yaml" if seq_dir is not None else None
        calib: tuple[float | None, float, int | None] = (None, 0.0, None)
        if calib_path is not None and calib_path.is_file():
            if calib_path not in calibs:
                calibs[calib_path] = read_calib(calib_path).radar_params()
            calib = calibs[calib_path]
        job = _Job(path, calib)
        _, choice = _read(job, opts)
        how.append(choice)
        jobs.append(job)
    for n, line in group_choices(how):
        print(f"ross radar: read {n} of {len(jobs)} scans: {line}", flush=True)
    return jobs


def cart(inputs: list[str], out_dir: str | Path, resolution_m: float, size_px: int,
         bin_resolution_m: float | None = None, layout: str = "auto", encoder_size: int | None = None) -> list[Path]:
    """Convert polar scans to 16-bit Cartesian PNGs in ``out_dir``; returns the written paths."""
    if resolution_m <= 0 or size_px <= 0:
        raise RossDataError(f"--resolution-m and --size-px must be positive, got {resolution_m}, {size_px}")
    if bin_resolution_m is not None and bin_resolution_m <= 0:
        raise RossDataError(f"--bin-resolution-m must be positive, got {bin_resolution_m}")
    opts = ReadOptions(layout, bin_resolution_m, encoder_size)
    jobs = _plan(_collect_inputs(inputs), opts)
    out = Path(out_dir)
    make_dir(out, "--out-dir")
    to_cart = PolarToCartesian(size_px, resolution_m)
    written: list[Path] = []
    for job in jobs:
        scan, _ = _read(job, opts)
        power = scan.power.astype(np.uint16) * np.uint16(257) if scan.power.dtype == np.uint8 else scan.power
        target = out / f"{job.path.stem}.png"
        write_png(target, to_cart(scan, power=power))
        written.append(target)
    return written


def compare(inputs: list[str], out: str | Path, resolution_m: float, size_px: int,
            bin_resolution_m: float | None = None, layout: str = "auto", encoder_size: int | None = None) -> Path:
    """One PNG with the scans of ``inputs`` side by side on the same grid; returns its path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ross.analysis.plots import save_png  # matplotlib only when drawing

    if resolution_m <= 0 or size_px <= 0:
        raise RossDataError(f"--resolution-m and --size-px must be positive, got {resolution_m}, {size_px}")
    opts = ReadOptions(layout, bin_resolution_m, encoder_size)
    jobs = _plan(_collect_inputs(inputs), opts)
    to_cart = PolarToCartesian(size_px, resolution_m)
    fig = Figure(figsize=(4.2 * len(jobs), 4.6), dpi=110)
    FigureCanvasAgg(fig)
    half = size_px * resolution_m / 2
    for i, job in enumerate(jobs):
        scan, _ = _read(job, opts)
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


def _read_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--layout", default="auto", choices=["auto", *LAYOUTS],
                   help="polar PNG layout (default: recognised by content)")
    p.add_argument("--bin-resolution-m", type=float, default=None,
                   help="range-bin size (m); wins over calib.yaml and the layout's known size")
    p.add_argument("--encoder-size", type=int, default=None, help="encoder counts per turn (default: calib.yaml, 5600)")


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
    _read_arguments(p)
    c = sub.add_parser("compare", help="scans side by side on the same Cartesian grid, one PNG")
    c.add_argument("inputs", nargs="+", metavar="INPUT", help="polar scan PNG files or folders of them")
    c.add_argument("--out", required=True, help="output PNG")
    c.add_argument("--resolution-m", type=float, required=True, help="Cartesian pixel size (m)")
    c.add_argument("--size-px", type=int, required=True, help="Cartesian image side (pixels)")
    _read_arguments(c)
    args = parser.parse_args(argv)
    read = {"bin_resolution_m": args.bin_resolution_m, "layout": args.layout, "encoder_size": args.encoder_size}
    if args.command == "compare":
        print(f"wrote {compare(args.inputs, args.out, args.resolution_m, args.size_px, **read)}")
    elif args.command == "cart":
        written = cart(args.inputs, args.out_dir, args.resolution_m, args.size_px, **read)
        print(f"wrote {len(written)} Cartesian PNG{'s' if len(written) != 1 else ''} to {args.out_dir}")
    return 0
