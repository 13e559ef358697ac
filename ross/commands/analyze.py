"""``ross analyze``: data analyses of the ROSS paper and of the radar itself.

``ross analyze intensity --data DIR --out OUT_DIR [--split train] [--bins 256]``
  the paper's Fig. 5: radar power histograms of the split's counted pixels per class
  aggregation, ``OUT_DIR/intensity.png`` and ``OUT_DIR/intensity.json`` (per panel: pixels,
  percentiles, share in 10 000..30 000, mean, std; per pair: overlap coefficient and
  Bhattacharyya distance on ``--bins`` bins; ``null`` where undefined or infinite).

``ross analyze radar-stats PATH... [--json FILE] [--max-scans 50]``
  scale-free statistics of polar scans (:mod:`ross.analysis.radar_stats`), one row per PATH
  (a polar PNG, or a folder searched recursively for ``radar/*.png``, else ``*.png``; at
  most ``--max-scans`` evenly spaced scans each), then the real Navtech band; a statistic
  outside it is marked ``!``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from ross.errors import RossConfigError, RossDataError
from ross.fileio import make_dir, write_text


def _json_safe(value: Any) -> Any:
    """NaN and infinities -> ``None`` (JSON has neither), recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


# -------------------------------------------------------------------------------------- intensity


def intensity(data: Path, out: Path, split: str = "train", bins: int = 256) -> dict[str, Any]:
    """Write ``out/intensity.png`` and ``out/intensity.json`` for ``split`` of ``data``; returns the JSON."""
    from ross.analysis.intensity import intensity_report, panel_histograms, part_histograms, plot_intensity
    from ross.analysis.splitdata import NUM_POWER, split_files

    if bins <= 0 or NUM_POWER % bins:
        raise RossConfigError(f"--bins {bins}: must divide {NUM_POWER} (e.g. 128, 256, 1024)")
    files = split_files(data, split)
    panels = panel_histograms(part_histograms(files))
    doc = {"data": str(Path(data).resolve()), "split": split, "sequences": [p.stem for p in files],
           **intensity_report(panels, bins)}
    doc = _json_safe(doc)
    make_dir(out, "--out")
    write_text(out / "intensity.json", json.dumps(doc, indent=2) + "\n")
    plot_intensity(panels, out / "intensity.png", bins, title=f"radar power per class, split {split!r} of {data}")
    return doc


def _intensity_table(doc: dict[str, Any]) -> str:
    def f(v: float | None, fmt: str) -> str:
        return "n/a" if v is None else format(v, fmt)

    lines = [f"{'panel':<22}{'pixels':>12}{'p5':>8}{'p50':>8}{'p95':>8}{'in 10k-30k':>12}{'mean':>9}{'std':>9}"]
    for p in doc["panels"].values():
        q = p["percentiles"]
        lines.append(f"{p['title']:<22}{p['count']:>12,}{f(q['5'], '.0f'):>8}{f(q['50'], '.0f'):>8}"
                     f"{f(q['95'], '.0f'):>8}{f(p['share_10000_30000'], '.1%'):>12}"
                     f"{f(p['mean'], '.0f'):>9}{f(p['std'], '.0f'):>9}")
    lines.append(f"{'pair':<36}{'overlap':>9}{'Bhattacharyya':>15}")
    for name, v in doc["pairs"].items():
        lines.append(f"{name:<36}{f(v['overlap'], '.3f'):>9}{f(v['bhattacharyya'], '.3f'):>15}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------ radar-stats


def polar_pngs(path: Path, max_scans: int) -> list[Path]:
    """The polar PNGs of ``path``: itself, or a folder's ``radar/*.png`` (else ``*.png``), evenly thinned."""
    from ross.analysis.splitdata import evenly_spaced

    if path.is_file():
        return [path]
    if not path.is_dir():
        raise RossDataError(f"{path}: not found (expected a polar radar PNG or a folder of them)")
    found = sorted(path.rglob("radar/*.png")) or sorted(path.rglob("*.png"))
    if not found:
        raise RossDataError(f"{path}: folder holds no .png polar scans (searched radar/*.png and *.png)")
    return [found[i] for i in evenly_spaced(len(found), max_scans)]


_FORMATS = {"skewness": ".2f", "kurtosis": ".1f", "bright_share": ".1%", "corr_azimuth": ".2f", "corr_range": ".2f"}


def radar_stats(paths: list[Path], max_scans: int = 50) -> dict[str, Any]:
    """``{"rows": [{"path", "scans", "stats", "outside"}], "band": {stat: [lo, hi]}}``."""
    from ross.analysis.radar_stats import load_polar_power, mean_statistics, outside_band, real_band

    band = real_band()
    rows = []
    for path in paths:
        scans = polar_pngs(path, max_scans)
        stats = mean_statistics(load_polar_power(p) for p in scans)
        rows.append({"path": str(path), "scans": len(scans), "stats": stats, "outside": outside_band(stats, band)})
    return {"rows": rows, "band": {k: list(v) for k, v in band.items()}}


def _stats_table(doc: dict[str, Any]) -> str:
    names = list(_FORMATS)
    width = max([len("real band")] + [len(r["path"]) for r in doc["rows"]])
    lines = [f"{'PATH':<{width}} {'scans':>5} " + " ".join(f"{n:>13}" for n in names)]
    for r in doc["rows"]:
        cells = [format(r["stats"][n], _FORMATS[n]) + ("!" if n in r["outside"] else " ") for n in names]
        lines.append(f"{r['path']:<{width}} {r['scans']:>5} " + " ".join(f"{c:>13}" for c in cells))
    band = [f"{format(lo, _FORMATS[n])}-{format(hi, _FORMATS[n])} " for n, (lo, hi) in doc["band"].items()]
    lines.append(f"{'real band':<{width}} {'':>5} " + " ".join(f"{c:>13}" for c in band))
    lines.append("! = outside the real Navtech band")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------- main


def main(argv: list[str]) -> int:
    """Entry point of ``ross analyze``."""
    parser = argparse.ArgumentParser(prog="ross analyze", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND")
    sub.required = True
    p = sub.add_parser("intensity", help="the paper's Fig. 5: power histograms per class aggregation")
    p.add_argument("--data", type=Path, required=True, help="folder of <sequence>.h5 files and splits.yaml")
    p.add_argument("--out", type=Path, required=True, help="folder for intensity.png and intensity.json")
    p.add_argument("--split", default="train", help="split analysed (default: train)")
    p.add_argument("--bins", type=int, default=256, help="histogram bins for the figure and the pair statistics")
    s = sub.add_parser("radar-stats", help="scale-free statistics of polar scans against real Navtech scans")
    s.add_argument("paths", nargs="+", type=Path, metavar="PATH", help="polar PNG or folder")
    s.add_argument("--json", type=Path, help="also write the rows and the band as JSON")
    s.add_argument("--max-scans", type=int, default=50, help="scans per PATH at most, evenly spaced (default 50)")
    args = parser.parse_args(argv)
    if args.command == "intensity":
        doc = intensity(args.data, args.out, args.split, args.bins)
        print(_intensity_table(doc))
        print(f"wrote {args.out / 'intensity.png'} and {args.out / 'intensity.json'}")
    else:
        doc = radar_stats(args.paths, args.max_scans)
        print(_stats_table(doc))
        if args.json:
            write_text(args.json, json.dumps(_json_safe(doc), indent=2) + "\n")
    return 0
