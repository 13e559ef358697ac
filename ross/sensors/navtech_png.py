"""Navtech polar PNG layouts, recognised by their content: ``ross16``, ``oxford``, ``boreas``, ``radiate``.

One row per azimuth in every layout but RADIATE's:

| layout | bits | metadata | power | bin size |
|---|---|---|---|---|
| ``ross16`` (the twin) | 16 | cols 0-3 int64 stamp (four uint16 words, least significant first), col 4 encoder, col 5 valid flag (65535 / 0) | cols 6.. | calib.yaml ``radar.resolution_m`` |
| ``oxford`` (Oxford Radar RobotCar) | 8 | cols 0-7 int64 UNIX us stamp (little endian), cols 8-9 uint16 encoder, col 10 valid flag (255 / 0) | cols 11.. | 3768 bins: 0.0432 m |
| ``boreas`` (Boreas-RT, Doppler) | 8 | as ``oxford``, but col 10 is the up-chirp flag, alternating 0 / 255 row by row | cols 11.. | 6848 bins: 0.04381 m |
| ``radiate`` (RADIATE) | 8 | none: the image is transposed, one *column* per azimuth (400), one row per range bin | all | 0.175 m |

:func:`detect_layout` decides from the image itself, not from its bit depth alone: a row layout
needs UNIX-microsecond timestamps that never decrease and span less than 2 s, encoder counts that
increase (one wrap at most) and a flag column of 0 / full-scale only; RADIATE is an 8-bit image
400 columns wide whose first columns are none of that. Anything else is an "unsupported layout"
error naming what was seen. :func:`read_navtech_png` reads a scan and says, in a
:class:`LayoutChoice`, which layout, bin size and encoder size it used and where each came from:
an option (``layout=``, ``bin_resolution_m=``, ``encoder_size=``) always wins; the calib.yaml's
values come next and must agree with a layout's known bin size; then the layout's own.

RADIATE scans carry no per-azimuth times or encoder counts: azimuth ``k`` of 400 is
``(k + 0.5) / 400`` of a turn clockwise from forward (as a Navtech encoder counts; this reproduces
RADIATE's own Cartesian images), and the azimuth times are spread over one period (4 Hz unless
given) with the middle azimuth at the scan's stamp (its file name, UNIX us).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ross.errors import RossConfigError, RossDataError
from ross.sensors.navtech import DEFAULT_ENCODER_SIZE, PolarScan, encoder_to_azimuth

LAYOUTS = ("ross16", "oxford", "boreas", "radiate")
ROSS16_META_COLS = 6
OXFORD_META_COLS = 11
RADIATE_AZIMUTHS = 400
RADIATE_RESOLUTION_M = 0.175
RADIATE_PERIOD_US = 250_000
#: known bin sizes (m) of the 8-bit row layouts by their number of range bins (verified on the real samples)
KNOWN_BINS_M: dict[int, tuple[float, str]] = {3768: (0.0432, "Oxford Radar RobotCar"), 6848: (0.04381, "Boreas-RT")}
#: UNIX microseconds between 2000-01-01 and 2100-01-01: what a real timestamp column holds
_UNIX_US = (946_684_800_000_000, 4_102_444_800_000_000)
_MAX_SPAN_US = 2_000_000
#: how the options are spelled in messages: config keys (``ross labels``: ``source.layout=``) or flags
OPTION_NAMES = {"layout": "layout", "bin_resolution_m": "bin_resolution_m", "encoder_size": "encoder_size"}
SOURCE_OPTION_NAMES = {k: f"source.{v}" for k, v in OPTION_NAMES.items()}
FLAG_NAMES = {"layout": "--layout", "bin_resolution_m": "--bin-resolution-m", "encoder_size": "--encoder-size"}


def _say(names: dict[str, str], key: str, value: object = "") -> str:
    """An option as the user writes it: ``source.layout=oxford``, ``--layout oxford``, ``bin_resolution_m=``."""
    name = names[key]
    if name.startswith("--"):
        return f"{name} {value}" if value != "" else name
    return f"{name}={value}"


@dataclass(frozen=True)
class LayoutChoice:
    """How a scan was read: its layout, bin size and encoder size, and where each came from."""

    layout: str
    layout_from: str  #: "option layout=..." or "detected: <what the content showed>"
    resolution_m: float
    resolution_from: str
    encoder_size: int
    encoder_from: str
    bins: int

    def describe(self) -> str:
        """One line: ``layout oxford (detected: ...), 3768 bins of 0.0432 m (...), encoder_size 5600 (...)``."""
        return (f"layout {self.layout} ({self.layout_from}), {self.bins} bins of {self.resolution_m:g} m "
                f"({self.resolution_from}), encoder_size {self.encoder_size} ({self.encoder_from})")

    def key(self) -> tuple:
        """What scans read alike share (the detection's evidence, which varies per scan, left out)."""
        return (self.layout, self.layout_from.split(":")[0], self.resolution_m, self.resolution_from,
                self.encoder_size, self.encoder_from, self.bins)


def group_choices(choices: list[LayoutChoice]) -> list[tuple[int, str]]:
    """``(count, line)`` per group of scans read alike, in first-seen order; the line is the first
    scan's :meth:`LayoutChoice.describe` (its evidence marked as the first scan's when a group has more)."""
    groups: dict[tuple, list[LayoutChoice]] = {}
    for c in choices:
        groups.setdefault(c.key(), []).append(c)
    out = []
    for members in groups.values():
        line = members[0].describe()
        if len(members) > 1:
            line = line.replace("(detected: ", "(detected, first scan: ", 1)
        out.append((len(members), line))
    return out


def read_png_image(path: Path) -> np.ndarray:
    """The single-channel 8- or 16-bit image of a polar PNG; a clear error otherwise."""
    if not path.is_file():
        raise RossDataError(f"{path}: radar scan file not found" if not path.exists()
                            else f"{path}: radar scan path is not a file")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise RossDataError(f"{path}: not a readable PNG image")
    if img.ndim != 2:
        raise RossDataError(f"{path}: unsupported layout: a {img.ndim}-channel image of shape {img.shape}; "
                            "polar radar PNGs are single-channel")
    if img.dtype not in (np.uint8, np.uint16):
        raise RossDataError(f"{path}: unsupported layout: pixel type {img.dtype}; polar radar PNGs are 8- or 16-bit")
    return img


def _row_metadata(img: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(stamps int64, encoder int64, flag)`` of a row layout (ross16 for 16-bit, oxford/boreas for 8-bit)."""
    if img.dtype == np.uint16:
        words = img[:, :4].astype(np.uint64)
        stamps = (words[:, 0] | (words[:, 1] << 16) | (words[:, 2] << 32) | (words[:, 3] << 48)).astype(np.int64)
        return stamps, img[:, 4].astype(np.int64), img[:, 5]
    meta = np.ascontiguousarray(img[:, :OXFORD_META_COLS])
    stamps = meta[:, :8].copy().view("<i8").ravel()
    encoder = meta[:, 8:10].copy().view("<u2").ravel().astype(np.int64)
    return stamps, encoder, meta[:, 10]


def _row_problems(img: np.ndarray) -> list[str]:
    """What in ``img`` contradicts a row layout (empty: it is one)."""
    meta_cols = ROSS16_META_COLS if img.dtype == np.uint16 else OXFORD_META_COLS
    if img.shape[1] <= meta_cols:
        return [f"{img.shape[1]} columns leave no power bins after {meta_cols} metadata columns"]
    if img.shape[0] < 2:
        return ["a single row"]
    stamps, encoder, flag = _row_metadata(img)
    problems = []
    if not np.all((stamps >= _UNIX_US[0]) & (stamps <= _UNIX_US[1])):
        problems.append(f"timestamps are not UNIX microseconds (row 0 holds {int(stamps[0])})")
    elif np.any(np.diff(stamps) < 0):
        problems.append(f"timestamps decrease in {int((np.diff(stamps) < 0).sum())} rows")
    elif stamps[-1] - stamps[0] > _MAX_SPAN_US:
        problems.append(f"timestamps span {(stamps[-1] - stamps[0]) / 1e6:.1f} s, longer than a revolution")
    steps = np.diff(encoder)
    if np.sum(steps < 0) > 1 or np.mean(steps == 0) > 0.5:
        problems.append(f"encoder counts are not increasing ({int(np.sum(steps < 0))} decreases, "
                        f"{int(np.sum(steps == 0))} repeats)")
    full = 65535 if img.dtype == np.uint16 else 255
    values = np.unique(flag)
    if not set(values.tolist()) <= {0, full}:
        problems.append(f"the flag column holds values other than 0 and {full} ({', '.join(map(str, values[:5]))}"
                        f"{' ...' if len(values) > 5 else ''})")
    return problems


def _alternating(flag: np.ndarray) -> bool:
    """True when the flag alternates row by row between two values (Boreas' chirp flag)."""
    return len(flag) >= 4 and flag[0] != flag[1] and bool(np.all(flag[::2] == flag[0]) and np.all(flag[1::2] == flag[1]))


def detect_layout(img: np.ndarray, where: str, names: dict[str, str] = OPTION_NAMES) -> tuple[str, str]:
    """``(layout, evidence)`` of a polar image from its content; :class:`RossDataError` "unsupported
    layout" with what was seen when no layout fits."""
    kind = f"{'16' if img.dtype == np.uint16 else '8'}-bit {img.shape[0]}x{img.shape[1]} image"
    problems = _row_problems(img)
    if not problems:
        stamps, encoder, flag = _row_metadata(img)
        span = (stamps[-1] - stamps[0]) / 1e3
        seen = (f"timestamps increasing over {span:.0f} ms, encoder {int(encoder.min())}..{int(encoder.max())} "
                "increasing")
        if img.dtype == np.uint16:
            return "ross16", f"detected: 16-bit, {seen}, valid flags"
        if _alternating(flag):
            return "boreas", f"detected: 8-bit, {seen}, col 10 alternating 0/255 (chirp flag)"
        return "oxford", f"detected: 8-bit, {seen}, col 10 valid flags ({int(np.sum(flag == 255))} of {len(flag)} valid)"
    if img.dtype == np.uint8 and img.shape[1] == RADIATE_AZIMUTHS and img.shape[0] > RADIATE_AZIMUTHS // 4:
        return "radiate", f"detected: 8-bit, {img.shape[1]} columns of azimuths x {img.shape[0]} range rows, no metadata"
    rows = "ross16" if img.dtype == np.uint16 else "oxford/boreas"
    raise RossDataError(f"{where}: unsupported layout: {kind}; as {rows} rows: {'; '.join(problems)}"
                        + ("" if img.dtype == np.uint16 else f"; not radiate ({img.shape[1]} columns, not 400)")
                        + f"; pass {_say(names, 'layout', '<' + '|'.join(LAYOUTS) + '>')} if you know it")


def _stamp_from_name(path: Path) -> int | None:
    stem = path.stem
    if stem.isdigit() and _UNIX_US[0] <= int(stem) <= _UNIX_US[1]:
        return int(stem)
    return None


def _resolution(path: Path, layout: str, bins: int, option: float | None, calib: float | None,
                names: dict[str, str]) -> tuple[float, str]:
    if option is not None:
        return float(option), f"option {_say(names, 'bin_resolution_m', f'{float(option):g}')}"
    known, dataset = (RADIATE_RESOLUTION_M, "RADIATE") if layout == "radiate" else \
        KNOWN_BINS_M.get(bins, (None, "")) if layout in ("oxford", "boreas") else (None, "")
    if calib is not None:
        if known is not None and abs(calib - known) > 5e-3 * known:
            raise RossDataError(f"{path}: calib.yaml radar.resolution_m {calib:g} m disagrees with the {known:g} m "
                                f"bins of {dataset} ({layout} layout, {bins} bins); correct calib.yaml, or pass "
                                f"{_say(names, 'bin_resolution_m')} to choose")
        return float(calib), "calib.yaml radar.resolution_m"
    if known is not None:
        return float(known), f"known for {dataset}" + ("" if layout == "radiate" else f": {bins} bins")
    raise RossDataError(f"{path}: {layout} layout with {bins} range bins of unknown size; pass "
                        f"{_say(names, 'bin_resolution_m')} (or set radar.resolution_m in calib.yaml)")


def read_navtech_png(
    path: str | Path,
    *,
    layout: str = "auto",
    bin_resolution_m: float | None = None,
    encoder_size: int | None = None,
    calib_resolution_m: float | None = None,
    calib_encoder_size: int | None = None,
    range_offset_m: float = 0.0,
    stamp_us: int | None = None,
    period_us: int | None = None,
    names: dict[str, str] = OPTION_NAMES,
) -> tuple[PolarScan, LayoutChoice]:
    """Read a polar radar PNG of any supported layout; the scan and how it was read.

    Args:
        layout: ``auto`` (recognised by :func:`detect_layout`) or one of :data:`LAYOUTS` (wins).
        bin_resolution_m: range-bin size (m); wins over calib.yaml and the layout's known size.
        encoder_size: encoder counts per turn; wins over calib.yaml and the default 5600.
        calib_resolution_m, calib_encoder_size: the sequence calib.yaml's ``radar`` values (or None).
        range_offset_m: range of the start of bin 0 (calib.yaml ``radar.range_offset_m``).
        stamp_us: a RADIATE scan's time (UNIX us; default: its file name).
        period_us: a RADIATE scan's revolution period (default 250 000 us, 4 Hz).
        names: how the three options are spelled in messages (:data:`OPTION_NAMES`, :data:`FLAG_NAMES`, ...).
    """
    path = Path(path)
    if layout != "auto" and layout not in LAYOUTS:
        raise RossConfigError(f"{_say(names, 'layout', repr(layout))}: expected auto or one of {', '.join(LAYOUTS)}")
    if bin_resolution_m is not None and not bin_resolution_m > 0:
        raise RossConfigError(f"{_say(names, 'bin_resolution_m', repr(bin_resolution_m))}: expected a positive number of metres")
    if encoder_size is not None and not int(encoder_size) > 0:
        raise RossConfigError(f"{_say(names, 'encoder_size', repr(encoder_size))}: expected a positive number of counts per turn")
    img = read_png_image(path)
    if layout == "auto":
        layout, layout_from = detect_layout(img, str(path), names)
    else:
        layout_from = f"option {_say(names, 'layout', layout)}"
        want = np.uint16 if layout == "ross16" else np.uint8
        if img.dtype != want:
            raise RossDataError(f"{path}: {_say(names, 'layout', layout)} is {np.dtype(want).itemsize * 8}-bit, the file is "
                                f"{img.dtype.itemsize * 8}-bit")
    if encoder_size is not None:
        enc, enc_from = int(encoder_size), f"option {_say(names, 'encoder_size', int(encoder_size))}"
    elif calib_encoder_size is not None:
        enc, enc_from = int(calib_encoder_size), "calib.yaml radar.encoder_size"
    else:
        enc, enc_from = DEFAULT_ENCODER_SIZE, "Navtech default"
    if layout == "radiate":
        scan = _radiate_scan(path, img, enc, stamp_us, period_us)
    else:
        scan = _row_scan(path, img, layout, enc, enc_from, names)
    res, res_from = _resolution(path, layout, scan.num_bins, bin_resolution_m, calib_resolution_m, names)
    scan.resolution_m, scan.range_offset_m = res, float(range_offset_m)
    return scan, LayoutChoice(layout, layout_from, res, res_from, enc, enc_from, scan.num_bins)


def _row_scan(path: Path, img: np.ndarray, layout: str, enc: int, enc_from: str, names: dict[str, str]) -> PolarScan:
    meta_cols = ROSS16_META_COLS if layout == "ross16" else OXFORD_META_COLS
    if img.shape[1] <= meta_cols:
        raise RossDataError(f"{path}: {img.shape[1]} columns leave no power bins after the {layout} layout's "
                            f"{meta_cols} metadata columns")
    stamps, encoder, flag = _row_metadata(img)
    if np.any(encoder >= enc):
        raise RossDataError(f"{path}: encoder counts up to {int(encoder.max())} exceed encoder_size {enc} "
                            f"({enc_from}); pass {_say(names, 'encoder_size')} (counts per turn)")
    chirp = None
    if layout == "ross16":
        valid = flag == 65535
    elif layout == "boreas":
        valid, chirp = np.ones(len(flag), dtype=bool), flag == 255
    else:
        valid = flag == 255
    return PolarScan(power=np.ascontiguousarray(img[:, meta_cols:]), azimuth_rad=encoder_to_azimuth(encoder, enc),
                     azimuth_time_us=stamps, resolution_m=0.0, encoder=encoder, encoder_size=enc, valid=valid,
                     chirp_up=chirp)


def _radiate_scan(path: Path, img: np.ndarray, enc: int, stamp_us: int | None, period_us: int | None) -> PolarScan:
    stamp = stamp_us if stamp_us is not None else _stamp_from_name(path)
    if stamp is None:
        raise RossDataError(f"{path}: a RADIATE scan holds no timestamps; name the file <t_us>.png (UNIX "
                            "microseconds, e.g. from Navtech_Polar.txt)")
    period = RADIATE_PERIOD_US if period_us is None else int(period_us)
    power = np.ascontiguousarray(img.T)  # (azimuths, bins)
    a = power.shape[0]
    k = np.arange(a)
    encoder = np.round((k + 0.5) * enc / a).astype(np.int64) % enc
    times = int(stamp) + np.round((k - a // 2) * period / a).astype(np.int64)
    return PolarScan(power=power, azimuth_rad=encoder_to_azimuth(encoder, enc), azimuth_time_us=times,
                     resolution_m=0.0, encoder=encoder, encoder_size=enc, valid=np.ones(a, dtype=bool))


def read_polar_png(
    path: str | Path,
    resolution_m: float | None = None,
    range_offset_m: float = 0.0,
    encoder_size: int = DEFAULT_ENCODER_SIZE,
    layout: str = "auto",
) -> PolarScan:
    """Read a polar radar PNG of any layout of this module (recognised by its
    content unless ``layout`` is given).

    ``resolution_m`` (the bin size) wins over a layout's known one and is required where there is
    none (``ross16``: it lives in the sequence's calib.yaml). :func:`read_navtech_png`
    also says how the scan was read.
    """
    scan, _ = read_navtech_png(path, layout=layout, bin_resolution_m=resolution_m, encoder_size=encoder_size,
                               range_offset_m=range_offset_m)
    return scan
