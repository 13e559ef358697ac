"""``ross report RUNS_DIR [--out FILE] [--csv FILE] [--split SPLIT] [--fig6 FILE.png]``: the ROSS paper's Table 1.

Every ``results.json`` below ``RUNS_DIR`` becomes a row: Ch1Cls3, Ch3Cls3, Ch1Cls2-1,
Ch3Cls2-1, Ch1Cls2-2, Ch3Cls2-2 in that order, then any other experiment by name. Columns are
the IoU of Ground, Bushes, Obstacles, then mIoU and mAcc, in percent with two decimals. A
merged class (``obstacles+bushes``) is written under each of its columns and marked, e.g.
``61.94 (obstacles+bushes)``. Class parts other than the paper's three get columns of their own.

``--fig6`` also writes the paper's Fig. 6 (the six configurations' confusion matrices, 2 x 3).

When several results share an experiment (and split), the newest wins: the latest
``created`` time written in the file, then the file's modification time.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path
from typing import Any

from ross.analysis.names import row_label
from ross.analysis.results import RESULTS_NAME, read_results
from ross.errors import RossDataError
from ross.fileio import write_text

PAPER_ORDER = ("ch1cls3", "ch3cls3", "ch1cls2_1", "ch3cls2_1", "ch1cls2_2", "ch3cls2_2")
PAPER_CLASSES = ("ground", "bushes", "obstacles")
def collect(runs_dir: str | Path, split: str | None = None) -> list[tuple[Path, dict[str, Any]]]:
    """The newest results per experiment below ``runs_dir`` (optionally of one split), in table order."""
    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        raise RossDataError(f"{runs_dir}: runs folder not found")
    newest: dict[str, tuple[tuple[str, float], Path, dict[str, Any]]] = {}
    for path in sorted(runs_dir.rglob(RESULTS_NAME)):
        try:
            doc = read_results(path)
        except RossDataError as e:
            print(f"ross report: warning: skipping {e}", file=sys.stderr)
            continue
        if split is not None and doc.get("split") != split:
            continue
        key = (str(doc.get("created") or ""), path.stat().st_mtime)
        exp = str(doc["experiment"])
        if exp not in newest or key > newest[exp][0]:
            newest[exp] = (key, path, doc)
    if not newest:
        where = f" of split {split!r}" if split else ""
        raise RossDataError(f"{runs_dir}: no {RESULTS_NAME}{where} found below this folder")
    order = {name: i for i, name in enumerate(PAPER_ORDER)}
    names = sorted(newest, key=lambda n: (order.get(n, len(order)), n))
    return [(newest[n][1], newest[n][2]) for n in names]


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.2f}"


def table_rows(results: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """Header and cells of the table: ``["", Ground, Bushes, Obstacles, (others), mIoU(%), mAcc(%)]``."""
    parts = list(PAPER_CLASSES)
    for doc in results:
        for cls in doc["classes"]:
            parts += [p for p in cls.split("+") if p not in parts]
    header = [""] + [f"{p.capitalize()}(%)" for p in parts] + ["mIoU(%)", "mAcc(%)"]
    rows = []
    for doc in results:
        cells = {p: "-" for p in parts}
        for cls in doc["classes"]:
            members = cls.split("+")
            value = _pct(doc["iou"].get(cls))
            for p in members:
                cells[p] = f"{value} ({cls})" if len(members) > 1 else value
        rows.append([row_label(str(doc["experiment"]))] + [cells[p] for p in parts]
                    + [_pct(doc["miou"]), _pct(doc["macc"])])
    return header, rows


def to_markdown(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def to_csv(header: list[str], rows: list[list[str]], sources: list[Path]) -> str:
    """The same table as CSV, with the first column named ``experiment`` and a ``source`` column."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["experiment"] + header[1:] + ["source"])
    for row, src in zip(rows, sources):
        writer.writerow(row + [str(src)])
    return buf.getvalue()


def main(argv: list[str]) -> int:
    """Entry point of ``ross report``."""
    parser = argparse.ArgumentParser(prog="ross report", description=__doc__.splitlines()[0])
    parser.add_argument("runs_dir", type=Path, help="folder searched recursively for results.json")
    parser.add_argument("--out", type=Path, help="also write the Markdown table to this file")
    parser.add_argument("--csv", type=Path, help="write the table as CSV to this file")
    parser.add_argument("--split", help="only results of this split (val, test, ...)")
    parser.add_argument("--fig6", type=Path, help="also write the paper's Fig. 6 confusion grid to this PNG")
    args = parser.parse_args(argv)
    found = collect(args.runs_dir, args.split)
    header, rows = table_rows([doc for _, doc in found])
    markdown = to_markdown(header, rows)
    print(markdown, end="")
    if args.out:
        write_text(args.out, markdown)
    if args.csv:
        write_text(args.csv, to_csv(header, rows, [p for p, _ in found]))
    if args.fig6:
        from ross.analysis.plots import plot_confusion_grid  # matplotlib: only when asked

        plot_confusion_grid([doc for _, doc in found], args.fig6)
    return 0
