"""The study's numbers: seeds aggregated, the paper's findings checked, the README written.

:func:`collect_study` reads what :mod:`ross.analysis.study` left below its output folder
(``runs/<config>/seed<s>/results.json`` and ``run.json``, ``baselines/*/results.json``,
``intensity/intensity.json``). Per configuration every metric becomes a :class:`Stat` (mean and
sample standard deviation over seeds). :func:`findings` decides each of the paper's claims from
those numbers with one rule, stated in the README: a difference counts when it exceeds the
larger standard deviation of the two sides (each needs >= 2 seeds; a deterministic baseline
has none); the Welch t statistic is reported beside it. :func:`render_readme` writes it all.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ross.analysis.names import row_label
from ross.analysis.report import PAPER_CLASSES
from ross.analysis.study import BASELINES, CLASS_SETS, CONFIGS, RUN_INFO, rel
from ross.fileio import read_yaml

#: Table 1 of the paper (IoU, fractions): DeepLabv3 on its real Warthog data
PAPER_TABLE1: dict[str, dict[str, Any]] = {
    "ch1cls3": {"iou": {"ground": 0.5238, "bushes": 0.3937, "obstacles": 0.4186}, "miou": 0.4454, "macc": 0.6122},
    "ch3cls3": {"iou": {"ground": 0.5211, "bushes": 0.5300, "obstacles": 0.4667}, "miou": 0.5060, "macc": 0.6695},
    "ch1cls2_1": {"iou": {"ground": 0.6055, "obstacles+bushes": 0.6194}, "miou": 0.6125, "macc": 0.7598},
    "ch3cls2_1": {"iou": {"ground": 0.6043, "obstacles+bushes": 0.6139}, "miou": 0.6091, "macc": 0.7571},
    "ch1cls2_2": {"iou": {"ground+bushes": 0.6917, "obstacles": 0.5766}, "miou": 0.6342, "macc": 0.7829},
    "ch3cls2_2": {"iou": {"ground+bushes": 0.6770, "obstacles": 0.5433}, "miou": 0.6101, "macc": 0.7667},
}
PAPER_DATA = ("DeepLabv3 on the paper's real data: Warthog with an Ouster OS1-128 and a Navtech CIR-DEV, "
              "5 training sequences (5940 radar frames), 2 evaluation sequences (1917 frames); one run each")
CLASS_NAMES = {"cls3": ["ground", "bushes", "obstacles"], "cls2_1": ["ground", "obstacles+bushes"],
               "cls2_2": ["ground+bushes", "obstacles"]}
#: intensity panels of Fig. 5 that each class set separates
CLASS_PAIRS = {"cls3": [("ground", "bushes"), ("ground", "obstacles"), ("bushes", "obstacles")],
               "cls2_1": [("ground", "obstacles+bushes")], "cls2_2": [("ground+bushes", "obstacles")]}
HOLDS, FAILS, UNSURE = "holds", "does not hold", "inconclusive"


# ----------------------------------------------------------------------------- statistics

@dataclass(frozen=True)
class Stat:
    """Values of one metric over seeds. ``exact``: one deterministic value (a baseline), spread 0."""

    values: tuple[float, ...]
    exact: bool = False

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float:
        return sum(self.values) / self.n if self.values else math.nan

    @property
    def std(self) -> float:
        """Sample standard deviation (ddof 1); 0 for an exact value, NaN for fewer than 2 values."""
        if self.exact:
            return 0.0
        if self.n < 2:
            return math.nan
        m = self.mean
        return math.sqrt(sum((v - m) ** 2 for v in self.values) / (self.n - 1))

    def fmt(self, scale: float = 100.0) -> str:
        """``52.38 ± 1.20`` (percent), ``52.38`` for one value, ``–`` for none."""
        if not self.values:
            return "–"
        if self.n < 2 or self.exact:
            return f"{scale * self.mean:.2f}"
        return f"{scale * self.mean:.2f} ± {scale * self.std:.2f}"


def stat_of(values: Iterable[float | None], exact: bool = False) -> Stat:
    """A :class:`Stat` of the non-null values."""
    return Stat(tuple(float(v) for v in values if v is not None and not math.isnan(float(v))), exact=exact)


@dataclass(frozen=True)
class Comparison:
    """``a − b`` with its spread: ``clear`` when |Δ| exceeds the larger std (None: a side lacks a spread)."""

    a: Stat
    b: Stat
    order_only: bool = False    # the paper's single numbers: the sign of Δ decides

    @property
    def delta(self) -> float:
        return self.a.mean - self.b.mean

    @property
    def spread(self) -> float:
        stds = [s.std for s in (self.a, self.b)]
        return 0.0 if self.order_only else max(stds) if all(not math.isnan(s) for s in stds) else math.nan

    @property
    def clear(self) -> bool | None:
        if not self.a.values or not self.b.values or math.isnan(self.spread):
            return None
        return abs(self.delta) > self.spread

    @property
    def sign(self) -> int:
        """+1 / −1 for a clear difference, 0 for none, and None-like 0 also when undecidable."""
        return (1 if self.delta > 0 else -1) if self.clear else 0

    def welch(self) -> tuple[float, float]:
        """Welch's t and its Welch–Satterthwaite degrees of freedom (NaN where undefined)."""
        va = self.a.std ** 2 / self.a.n if self.a.n else math.nan
        vb = self.b.std ** 2 / self.b.n if self.b.n else math.nan
        se2 = va + vb
        if math.isnan(se2):
            return math.nan, math.nan
        if se2 == 0:
            return (math.copysign(math.inf, self.delta) if self.delta else math.nan), math.nan
        num = se2 ** 2
        den = sum(v ** 2 / (s.n - 1) for v, s in ((va, self.a), (vb, self.b)) if s.n > 1 and v > 0)
        return self.delta / math.sqrt(se2), (num / den if den else math.nan)

    def describe(self, scale: float = 100.0) -> str:
        """``Δ = +6.06 points (larger std 1.20, Welch t = 5.1, df 3.8)``."""
        text = f"Δ = {scale * self.delta:+.2f} points"
        if self.order_only:
            return text
        if math.isnan(self.spread):
            return text + " (no spread: fewer than 2 seeds)"
        t, df = self.welch()
        tt = "" if math.isnan(t) else f", Welch t = {t:.1f}" + ("" if math.isnan(df) else f", df {df:.1f}")
        return text + f" (larger std {scale * self.spread:.2f}{tt})"


# ----------------------------------------------------------------------------- collecting

@dataclass
class RunRecord:
    """One training run: its results.json and run.json (wall time, machine)."""

    config: str
    seed: int | None
    doc: dict[str, Any]
    path: Path
    info: dict[str, Any] = field(default_factory=dict)


@dataclass
class ConfigResult:
    """One configuration over its seeds."""

    name: str
    classes: list[str]
    runs: list[RunRecord]

    def metric(self, key: str) -> Stat:
        return stat_of(r.doc.get(key) for r in self.runs)

    def iou(self, cls: str) -> Stat:
        return stat_of((r.doc.get("iou") or {}).get(cls) for r in self.runs)

    @property
    def seeds(self) -> list[int | None]:
        return [r.seed for r in self.runs]


@dataclass
class Study:
    """Everything below a study folder."""

    configs: dict[str, ConfigResult]
    baselines: dict[str, dict[str, Any]]
    intensity: dict[str, Any] | None
    steps: list[dict[str, Any]]            # every run.json / <step>.json found (wall time, machine)

    def baseline_miou(self, experiment: str) -> Stat:
        doc = self.baselines.get(experiment)
        return stat_of([doc.get("miou")] if doc else [], exact=True)

    def best_baseline(self, classes: str) -> tuple[str, float] | None:
        """The baseline with the highest mIoU of a class set: ``(experiment, miou)``."""
        found = [(exp, doc["miou"]) for exp, doc in self.baselines.items()
                 if exp.endswith(f"_{classes}") and doc.get("miou") is not None]
        return max(found, key=lambda e: e[1]) if found else None


def _read_json(path: Path) -> dict[str, Any] | None:
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return doc if isinstance(doc, dict) else None


def collect_study(out_dir: str | Path) -> Study:
    """Read a study folder (missing parts are empty); every seed folder present counts."""
    from ross.analysis.results import RESULTS_NAME, read_results
    from ross.errors import RossDataError

    out = Path(out_dir)
    configs = {}
    for name, (_, cls) in CONFIGS.items():
        runs = []
        for path in sorted((out / "runs" / name).glob(f"seed*/{RESULTS_NAME}"), key=lambda p: _seed(p.parent)):
            try:
                doc = read_results(path)
            except RossDataError:
                continue
            runs.append(RunRecord(name, _seed(path.parent), doc, path.parent,
                                  _read_json(path.parent / RUN_INFO) or {}))
        configs[name] = ConfigResult(name, CLASS_NAMES[cls], runs)
    baselines = {}
    for path in sorted((out / "baselines").glob(f"*/{RESULTS_NAME}")):
        try:
            doc = read_results(path)
        except RossDataError:
            continue
        doc["_dir"] = str(path.parent)
        baselines[str(doc["experiment"])] = doc
    intensity = _read_json(out / "intensity" / "intensity.json")
    steps = [d for p in sorted(out.rglob("*.json")) if p.name == RUN_INFO or p.parent.name == "data"
             for d in [_read_json(p)] if d and "wall_s" in d]
    return Study(configs, baselines, intensity, steps)


def _seed(folder: Path) -> int | None:
    tail = folder.name.removeprefix("seed")
    return int(tail) if tail.isdigit() else None


# ----------------------------------------------------------------------------- findings

@dataclass
class Finding:
    key: str
    claim: str
    verdict: str
    evidence: str
    paper: str = ""            # the same rule on the paper's Table 1 (order only), where it applies


def _paper_stat(config: str, key: str, cls: str | None = None) -> Stat:
    row = PAPER_TABLE1[config]
    return stat_of([row["iou"].get(cls) if cls else row[key]])


def _config_stats(study: Study | None, config: str, key: str, cls: str | None = None) -> Stat:
    if study is None:
        return _paper_stat(config, key, cls)
    res = study.configs[config]
    return res.iou(cls) if cls else res.metric(key)


def _verdict(signs: Sequence[int | None], want: int = 1) -> str:
    """Every comparison clearly in the claimed direction: holds; any clearly against it: does not hold."""
    if any(s == -want for s in signs):
        return FAILS
    if signs and all(s == want for s in signs):
        return HOLDS
    return UNSURE


def _sign(c: Comparison) -> int | None:
    return None if c.clear is None else c.sign


def _n(study: Study, config: str) -> str:
    return f"n={len(study.configs[config].runs)}"


def finding_ch3_vs_ch1(study: Study) -> Finding:
    """(a) Three stacked scans beat one on three classes (mIoU of Ch3Cls3 vs Ch1Cls3)."""
    claim = "Ch3 beats Ch1 on three classes (mIoU, Ch3Cls3 vs Ch1Cls3)"
    c = Comparison(study.configs["ch3cls3"].metric("miou"), study.configs["ch1cls3"].metric("miou"))
    paper = Comparison(_paper_stat("ch3cls3", "miou"), _paper_stat("ch1cls3", "miou"), order_only=True)
    paper_text = f"paper: {paper.describe()} ({_verdict([paper.sign])} by order)"
    if not c.a.values or not c.b.values:
        return Finding("a", claim, UNSURE, "no results for Ch1Cls3 and Ch3Cls3 yet", paper_text)
    per_class = ", ".join(
        f"{cls} {100 * Comparison(study.configs['ch3cls3'].iou(cls), study.configs['ch1cls3'].iou(cls)).delta:+.2f}"
        for cls in CLASS_NAMES["cls3"])
    evidence = (f"Ch3Cls3 {c.a.fmt()} ({_n(study, 'ch3cls3')}) vs Ch1Cls3 {c.b.fmt()} ({_n(study, 'ch1cls3')}): "
                f"{c.describe()}; per class Δ IoU: {per_class}")
    return Finding("a", claim, _verdict([_sign(c)]), evidence, paper_text)


def _merges(study: Study | None) -> list[tuple[str, Comparison]]:
    out = []
    for ch in ("ch1", "ch3"):
        for merged in ("cls2_1", "cls2_2"):
            a = _config_stats(study, f"{ch}{merged}", "miou")
            b = _config_stats(study, f"{ch}cls3", "miou")
            name = f"{row_label(ch + merged)} vs {row_label(ch + 'cls3')}"
            out.append((name, Comparison(a, b, order_only=study is None)))
    return out


def finding_merges_easier(study: Study) -> Finding:
    """(b) Either two-class merge has a higher mIoU than three classes, for Ch1 and Ch3."""
    claim = "two-class merges are easier than three classes (mIoU of Cls2-1 and Cls2-2 above Cls3, Ch1 and Ch3)"
    comps = [(name, c) for name, c in _merges(study) if c.a.values and c.b.values]
    paper = _merges(None)
    paper_text = "paper: " + ", ".join(f"{n} {c.describe()}" for n, c in paper) + \
        f" ({_verdict([c.sign for _, c in paper])} by order)"
    if not comps:
        return Finding("b", claim, UNSURE, "no results for the Cls3 and Cls2 configurations yet", paper_text)
    parts = [f"{name}: {c.a.fmt()} vs {c.b.fmt()}, {c.describe()}" for name, c in comps]
    chance = [f"{cls} {100 * m:.2f}" for cls in CLASS_SETS
              for m in [(study.baselines.get(f"majority_{cls}") or {}).get("miou")] if m is not None]
    if chance:
        parts.append("for scale, the majority class alone scores mIoU " + ", ".join(chance))
    signs = [_sign(c) for _, c in comps] + [None] * (4 - len(comps))
    return Finding("b", claim, _verdict(signs), "; ".join(parts), paper_text)


def _ranking(study: Study | None, config: str) -> tuple[str, list[int | None], list[int | None]]:
    """``(order text, signs for 'ground highest', signs for 'obstacles lowest')`` of a Cls3 config."""
    iou = {cls: _config_stats(study, config, "iou", cls) for cls in CLASS_NAMES["cls3"]}
    order = sorted(iou, key=lambda k: -iou[k].mean if iou[k].values else math.inf)
    text = f"{row_label(config)}: " + " > ".join(f"{k} {iou[k].fmt()}" for k in order)
    oo = study is None
    top = [_sign(Comparison(iou["ground"], iou[k], order_only=oo)) for k in ("bushes", "obstacles")]
    bottom = [_sign(Comparison(iou[k], iou["obstacles"], order_only=oo)) for k in ("ground", "bushes")]
    return text, top, bottom


def finding_class_ranking(study: Study) -> Finding:
    """(c) Ground has the highest IoU and obstacles the lowest, in both Cls3 configurations."""
    claim = "ground is the easiest class and obstacles the hardest (per-class IoU, Ch1Cls3 and Ch3Cls3)"
    ranked = [(cfg, *_ranking(study, cfg)) for cfg in ("ch1cls3", "ch3cls3") if study.configs[cfg].runs]
    paper = [_ranking(None, cfg) for cfg in ("ch1cls3", "ch3cls3")]
    paper_text = "paper: " + "; ".join(t for t, _, _ in paper) + \
        f" ({_verdict([s for _, top, bot in paper for s in top + bot])} by order)"
    if not ranked:
        return Finding("c", claim, UNSURE, "no Cls3 results yet", paper_text)
    signs = [s for _, _, top, bottom in ranked for s in top + bottom] + [None] * (8 - 4 * len(ranked))
    parts = []
    for cfg, text, top, bottom in ranked:
        what = ["ground clearly highest" if all(s == 1 for s in top) else
                "ground clearly not highest" if any(s == -1 for s in top) else "ground not clearly highest",
                "obstacles clearly lowest" if all(s == 1 for s in bottom) else
                "obstacles clearly not lowest" if any(s == -1 for s in bottom) else "obstacles not clearly lowest"]
        parts.append(f"{text} ({', '.join(what)}, {_n(study, cfg)})")
    return Finding("c", claim, _verdict(signs), "; ".join(parts), paper_text)


def intensity_pairs(doc: Mapping[str, Any] | None) -> dict[tuple[str, str], dict[str, float]]:
    """``{(a, b): {"overlap": .., "bhattacharyya": ..}}`` from intensity.json's ``pairs``
    (``{"a vs b": {...}}``, as :func:`ross.analysis.intensity.intensity_summary` writes them)."""
    out = {}
    for key, entry in ((doc or {}).get("pairs") or {}).items():
        a, b = key.split(" vs ", 1)
        out[(a, b)] = {k: float(entry[k]) for k in ("overlap", "bhattacharyya") if k in entry}
    return out


def _pair(pairs: Mapping[tuple[str, str], dict[str, float]], a: str, b: str) -> dict[str, float] | None:
    return pairs.get((a, b)) or pairs.get((b, a))


def finding_no_threshold(study: Study) -> Finding:
    """(d) No single intensity threshold separates the classes: the models beat the best threshold."""
    claim = "no threshold works (best power threshold's mIoU below the models'; class intensities overlap)"
    parts, signs = [], []
    for cls in CLASS_SETS:
        thr = study.baseline_miou(f"threshold_{cls}")
        models = [study.configs[f"{ch}{cls}"] for ch in ("ch1", "ch3") if study.configs[f"{ch}{cls}"].runs]
        if not thr.values or not models:
            signs.append(None)
            parts.append(f"{cls}: " + ("no threshold baseline" if not thr.values else "no model results"))
            continue
        best = max(models, key=lambda r: r.metric("miou").mean)
        c = Comparison(best.metric("miou"), thr)
        signs.append(_sign(c))
        maj = study.baseline_miou(f"majority_{cls}")
        parts.append(f"{cls}: best model {row_label(best.name)} {c.a.fmt()} vs best threshold {thr.fmt()}"
                     + (f" (majority {maj.fmt()})" if maj.values else "") + f", {c.describe()}")
    pairs = intensity_pairs(study.intensity)
    shown = []
    for cls in CLASS_SETS:
        for a, b in CLASS_PAIRS[cls]:
            p = _pair(pairs, a, b)
            if p and "overlap" in p:
                bd = f", Bhattacharyya {p['bhattacharyya']:.3f}" if "bhattacharyya" in p else ""
                shown.append(f"{a}–{b} {p['overlap']:.2f}{bd}")
    parts.append("intensity overlap coefficients: " + ("; ".join(shown) if shown else "no intensity study yet"))
    panels = (study.intensity or {}).get("panels") or {}
    shares = [f"{name} {p['share_10000_30000']:.2f}" for name, p in panels.items()
              if isinstance(p, Mapping) and isinstance(p.get("share_10000_30000"), (int, float))]
    if shares:
        parts.append("share of power values in 10000–30000: " + ", ".join(shares))
    return Finding("d", claim, _verdict(signs), "; ".join(parts))


def findings(study: Study) -> list[Finding]:
    """The four checks (a)–(d), in that order."""
    return [finding_ch3_vs_ch1(study), finding_merges_easier(study), finding_class_ranking(study),
            finding_no_threshold(study)]


# ----------------------------------------------------------------------------- tables

def _cells(classes: Sequence[str], value_of: Mapping[str, str]) -> list[str]:
    """Ground / Bushes / Obstacles cells; a merged class under each of its columns, marked (not when empty)."""
    cells = {p: "-" for p in PAPER_CLASSES}
    for cls in classes:
        members = cls.split("+")
        for p in members:
            if p in cells:
                merged = len(members) > 1 and value_of[cls] not in ("–", "-")
                cells[p] = f"{value_of[cls]} ({cls})" if merged else value_of[cls]
    return [cells[p] for p in PAPER_CLASSES]


def _md(header: Sequence[str], rows: Iterable[Sequence[str]]) -> str:
    rule = "|".join("---" if i == 0 else "---:" for i in range(len(header)))
    lines = ["| " + " | ".join(header) + " |", f"|{rule}|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def table1(study: Study) -> str:
    """Our Table 1 (mean ± std over seeds) with the paper's row under each configuration."""
    header = ["Configuration", "Source", "n", "Ground(%)", "Bushes(%)", "Obstacles(%)", "mIoU(%)", "mAcc(%)",
              "mIoU − best baseline"]
    rows = []
    for name, res in study.configs.items():
        cls = CONFIGS[name][1]
        values = {c: res.iou(c).fmt() for c in res.classes}
        miou = res.metric("miou")
        best = study.best_baseline(cls)
        margin = "–"
        if best and miou.values:
            c = Comparison(miou, stat_of([best[1]], exact=True))
            flag = "" if c.clear is None else (" (> std)" if c.clear else " (within std)")
            margin = f"{100 * c.delta:+.2f} vs {best[0]}{flag}"
        rows.append([row_label(name), "ours (twin)", str(len(res.runs))] + _cells(res.classes, values)
                    + [miou.fmt(), res.metric("macc").fmt(), margin])
        paper = PAPER_TABLE1[name]
        pvalues = {c: f"*{100 * v:.2f}*" for c, v in paper["iou"].items()}
        rows.append([row_label(name), "*paper (real data)*", "1"] + _cells(list(paper["iou"]), pvalues)
                     + [f"*{100 * paper['miou']:.2f}*", f"*{100 * paper['macc']:.2f}*", "–"])
    return _md(header, rows)


def baseline_table(study: Study) -> str:
    """The baselines in Table 1's layout: majority, best threshold, CFAR CA and OS per class set."""
    header = ["Baseline", "Classes", "Ground(%)", "Bushes(%)", "Obstacles(%)", "mIoU(%)", "mAcc(%)"]
    rows = []
    for cls in CLASS_SETS:
        for _, _, prefix in BASELINES:
            exp = f"{prefix}_{cls}"
            doc = study.baselines.get(exp)
            label = row_label(f"ch1{cls}")[3:]
            if doc is None:
                rows.append([exp, label, "-", "-", "-", "–", "–"])
                continue
            values = {c: _pct(v) for c, v in (doc.get("iou") or {}).items()}
            rows.append([exp, label] + _cells(list(doc["classes"]), values)
                        + [_pct(doc.get("miou")), _pct(doc.get("macc"))])
    return _md(header, rows)


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{100 * v:.2f}"


def run_rows(study: Study) -> list[dict[str, Any]]:
    """One flat record per run and baseline (results.csv / results.json)."""
    out = []
    for res in study.configs.values():
        for r in res.runs:
            out.append(_flat("model", r.config, r.seed, r.doc, r.info.get("wall_s"), r.path))
    for exp, doc in study.baselines.items():
        info = _read_json(Path(doc["_dir"]) / RUN_INFO) or {}
        out.append(_flat("baseline", exp, None, doc, info.get("wall_s"), Path(doc["_dir"])))
    return out


def _flat(kind: str, exp: str, seed: int | None, doc: Mapping[str, Any], wall: float | None,
          path: Path) -> dict[str, Any]:
    row: dict[str, Any] = {"kind": kind, "experiment": exp, "seed": seed, "split": doc.get("split")}
    for cls in ("ground", "bushes", "obstacles", "obstacles+bushes", "ground+bushes"):
        row[f"iou_{cls}"] = (doc.get("iou") or {}).get(cls)
    row.update(miou=doc.get("miou"), macc=doc.get("macc"), aacc=doc.get("aacc"), wall_s=wall, run_dir=rel(path))
    return row


def summary(study: Study) -> dict[str, Any]:
    """``results.json`` beside the README: every run, each configuration's mean/std/n, the findings."""
    def ms(s: Stat) -> dict[str, Any]:
        return {"mean": s.mean if s.values else None, "std": None if math.isnan(s.std) else s.std, "n": s.n}

    configs = {name: {"n": len(r.runs), "seeds": r.seeds, "miou": ms(r.metric("miou")), "macc": ms(r.metric("macc")),
                      "iou": {c: ms(r.iou(c)) for c in r.classes}} for name, r in study.configs.items()}
    return {"runs": run_rows(study), "configurations": configs, "paper_table1": PAPER_TABLE1,
            "findings": [vars(f) for f in findings(study)]}


def to_csv(rows: Sequence[Mapping[str, Any]]) -> str:
    buf = io.StringIO()
    keys = list(rows[0]) if rows else ["kind", "experiment", "seed", "miou"]
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: "" if row.get(k) is None else row[k] for k in keys})
    return buf.getvalue()


def pooled_docs(study: Study) -> list[dict[str, Any]]:
    """Per configuration, a results document of its confusion matrices summed over seeds (Fig. 6)."""
    import numpy as np

    from ross.analysis.metrics import named_metrics

    docs = []
    for name, res in study.configs.items():
        if not res.runs:
            continue
        m = sum(np.asarray(r.doc["confusion_matrix"], dtype=np.float64) for r in res.runs)
        doc = {"experiment": name, "classes": res.classes, "confusion_matrix": m.tolist(),
               "split": res.runs[0].doc.get("split"), "seeds": res.seeds}
        doc.update(named_metrics(m, res.classes))
        docs.append(doc)
    return docs


# ----------------------------------------------------------------------------- data and machines

def data_summary(h5_dir: str | Path, chunk: int = 64) -> dict[str, Any] | None:
    """Sequences, scans and Cls3 class shares of the labelled (valid, non-void) pixels per split.

    Read from the HDF5 files (``/label`` remapped to Cls3, ``/valid``); ``labels_report.json``'s
    label fidelity is added when present. None when the folder has no ``splits.yaml``.
    """
    import h5py
    import numpy as np

    from ross.taxonomy import IGNORE_INDEX, build_remap

    h5_dir = Path(h5_dir)
    if not (h5_dir / "splits.yaml").is_file():
        return None
    cls3 = CLASS_NAMES["cls3"]
    from ross.datasets.labelgen.fidelity import CLS3_GROUPS

    remap = build_remap(cls3, CLS3_GROUPS)
    out: dict[str, Any] = {"h5_dir": rel(h5_dir), "splits": {}}
    for split, names in (read_yaml(h5_dir / "splits.yaml") or {}).items():
        counts = np.zeros(len(cls3), dtype=np.int64)
        scans = pixels = valid = 0
        grid = None
        for seq in names or []:
            path = h5_dir / f"{seq}.h5"
            if not path.is_file():
                continue
            with h5py.File(path, "r") as f:
                n = f["label"].shape[0]
                grid = grid or {"size_px": int(f.attrs.get("size_px", f["label"].shape[-1])),
                                "resolution_m": float(f.attrs.get("resolution_m", float("nan")))}
                scans += n
                for i in range(0, n, chunk):
                    lab, val = f["label"][i:i + chunk], f["valid"][i:i + chunk]
                    pixels += lab.size
                    valid += int(val.sum())
                    ids = remap[lab[val]]
                    counts += np.bincount(ids[ids != IGNORE_INDEX], minlength=len(cls3))[: len(cls3)]
        total = int(counts.sum())
        out["splits"][split] = {
            "sequences": list(names or []), "scans": scans, "valid_share": valid / pixels if pixels else None,
            "labelled_pixels": total,
            "class_shares": {c: (int(k) / total if total else None) for c, k in zip(cls3, counts)}, "grid": grid,
        }
    report = _read_json(h5_dir / "labels_report.json")
    overall = (report or {}).get("overall_cls3")
    if overall:
        out["label_fidelity"] = {k: overall.get(k) for k in ("iou", "miou", "agreement", "coverage")}
    return out


def _hms(seconds: float | None) -> str:
    if seconds is None:
        return "–"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def _machine_text(m: Mapping[str, Any]) -> str:
    gpus = ", ".join(m.get("gpus") or []) or "none"
    return (f"CPU {m.get('cpu')}, {m.get('cores')} cores usable; torch {m.get('torch')}; GPU: {gpus}; "
            f"Python {m.get('python')}, {m.get('platform')}")


# ----------------------------------------------------------------------------- the README

@dataclass
class ReadmeContext:
    """What the README says beside the numbers: how the study was run and on what data."""

    preset: str
    recipe: str | None
    seeds: Sequence[int]
    invocation: str
    commands: Sequence[str] = ()
    data: Mapping[str, Any] | None = None
    figures: Sequence[str] = ()            # file names beside the README (fig5_intensity.png, ...)
    notes: Sequence[str] = ()


def render_readme(study: Study, ctx: ReadmeContext) -> str:
    """The whole ``experiments/paper/README.md``."""
    lines = _intro_section() + _table_section(study, ctx) + _findings_section(study) + _figures_section(study, ctx)
    lines += _data_section(ctx)
    lines += _time_section(study)
    lines += _commands_section(study, ctx)
    return "\n".join(lines).rstrip() + "\n"


def _intro_section() -> list[str]:
    """Title, what the page is, and how to run the study."""
    return [
        "# The ROSS paper's study on the digital twin",
        "",
        "Table 1 of Jiang & Saripalli, *ROSS: Radar Off-road Semantic Segmentation* — the six "
        "configurations (Ch1/Ch3 × Cls3/Cls2-1/Cls2-2), each trained with several seeds — beside the "
        "paper's own numbers, with the baselines the paper argues against (majority class, power "
        "threshold, CFAR), its intensity study (Fig. 5), the confusion matrices (Fig. 6) and a check of "
        "which of its findings hold here. Everything below the commands is generated by `run.py`.",
        "",
        "```bash",
        "python experiments/paper/run.py                       # twin preset `study`, recipe study_cpu, seeds 0 1 2",
        "python experiments/paper/run.py --dry-run             # list every command; done ones are marked skipped",
        "python experiments/paper/run.py --recipe paper_gpu --seeds 0 1 2 3 4 --out /scratch/paper   # a GPU recipe",
        "python experiments/paper/run.py --report-only         # rewrite this README from the runs there are",
        "python experiments/paper/run.py --preset quick --recipe none -- trainer.max_steps=2   # a smoke run",
        "```",
        "",
        "Resumable: a step whose output exists (a run's `results.json`, a baseline's `results.json`, "
        "`intensity.json`, the HDF5 folder) is skipped; a training killed half-way (its folder without "
        "`results.json`) is cleared and trained again from the start. Each run's output is in its "
        "folder's `run.log`, its command, exit code, wall time and machine in `run.json`.",
        "",
    ]


def _table_section(study: Study, ctx: ReadmeContext) -> list[str]:
    """Table 1 (ours beside the paper's) and the baselines."""
    n_runs = sum(len(r.runs) for r in study.configs.values())
    seeds_per = sorted({len(r.runs) for r in study.configs.values()})
    n_text = f"{seeds_per[0]}" if len(seeds_per) == 1 else f"{seeds_per[0]}–{seeds_per[-1]}"
    lines = [
        f"## Table 1 (ours: twin preset `{ctx.preset}`, "
        f"{f'recipe `{ctx.recipe}`' if ctx.recipe else 'no recipe (the default config)'}, "
        f"mean ± std over n seeds; *paper*: its real data)",
        "",
        (f"{n_runs} training runs, n = {n_text} seeds per configuration. " if n_runs else "No training run yet. ")
        + "IoU per class, mIoU and mAcc "
        "(DESIGN §6) on the validation split, of the checkpoint `train.py` validates at the end of each "
        "run (the best by the recipe's monitor, or the last when it monitors nothing); a merged class is "
        "written under both its columns. *Italic rows are the paper's Table 1*: " + PAPER_DATA + ". "
        "The last column is the mean mIoU minus the best baseline of the same class set, "
        "marked whether it exceeds the configuration's std.",
        "",
        table1(study),
        "## Baselines (validation split, deterministic: one run each)",
        "",
        baseline_table(study),
    ]
    for cls in CLASS_SETS:
        best = study.best_baseline(cls)
        if best:
            lines.append(f"- best baseline, {row_label('ch1' + cls)[3:]}: `{best[0]}` mIoU {100 * best[1]:.2f}")
    return lines


def _findings_section(study: Study) -> list[str]:
    """Which of the paper's findings hold, with the rule that decides."""
    lines = ["", "## Which of the paper's findings hold here", "",
             "Rule: a difference counts when it exceeds the larger standard deviation of the two sides "
             "(each side needs ≥ 2 seeds; a baseline is exact); Welch's t is given beside it. A claim "
             "**holds** when every comparison it makes is a clear difference in its direction, **does "
             "not hold** when any comparison is a clear difference against it, and is "
             "**inconclusive** otherwise (differences within the spread, or results missing). The "
             "*paper* line applies the same comparisons to the paper's single numbers by order alone.", ""]
    for f in findings(study):
        lines.append(f"- **({f.key}) {f.claim}: {f.verdict}.** {f.evidence}.")
        if f.paper:
            lines.append(f"  *{f.paper}.*")
    lines.append("")
    return lines


def _figures_section(study: Study, ctx: ReadmeContext) -> list[str]:
    """Fig. 5 and Fig. 6 with their captions (nothing when there are no figures)."""
    if not ctx.figures:
        return []
    lines = ["## Figures", ""]
    split = (study.intensity or {}).get("split", "training")
    captions = {"fig5_intensity.png": f"Fig. 5: radar power per class ({split} split), as the paper's Fig. 5",
                "fig6_confusion.png": "Fig. 6: row-normalised confusion matrices, each configuration's "
                                      "matrices summed over its seeds"}
    for name in ctx.figures:
        lines += [f"![{captions.get(name, name)}]({name})", "", f"*{captions.get(name, name)}.*", ""]
    return lines


def _commands_section(study: Study, ctx: ReadmeContext) -> list[str]:
    """The invocation, every command, where each run's files are, and the notes."""
    lines = ["## Commands", "", f"This file was written by `{ctx.invocation}`; the study's steps:", ""]
    if ctx.commands:
        lines += ["<details><summary>every command</summary>", "", "```bash", *ctx.commands, "```", "",
                  "</details>", ""]
    if sum(len(r.runs) for r in study.configs.values()) or study.baselines:
        lines += ["Per run: `results.json`, `confusion.png`, `run.log`, `run.json` in `runs/<config>/seed<s>/` "
                  "of the study folder; all runs and baselines in one table: [results.csv](results.csv), "
                  "[results.json](results.json).", ""]
    for note in ctx.notes:
        lines.append(f"- {note}")
    return lines


def _data_section(ctx: ReadmeContext) -> list[str]:
    lines = ["## Data", ""]
    d = ctx.data
    if not d:
        return lines + [f"Twin preset `{ctx.preset}`: no HDF5 folder yet.", ""]
    lines.append(f"Twin preset `{ctx.preset}` (`conf/sim/preset/{ctx.preset}.yaml`), labels generated from the "
                 f"twin's LIDAR (`{d['h5_dir']}`).")
    lines += ["", "| Split | Sequences | Scans | Grid | Valid pixels | Ground | Bushes | Obstacles |",
              "|---|---:|---:|---|---:|---:|---:|---:|"]
    for split, s in d["splits"].items():
        g = s.get("grid") or {}
        grid = f"{g.get('size_px')} px @ {g.get('resolution_m')} m" if g else "–"
        shares = [_pct(s["class_shares"].get(c)) for c in CLASS_NAMES["cls3"]]
        lines.append(f"| {split} | {len(s['sequences'])} | {s['scans']} | {grid} | {_pct(s['valid_share'])} % | "
                     + " | ".join(f"{v} %" for v in shares) + " |")
    lines += ["", "Class shares are of the labelled pixels (valid, not void) in Cls3."]
    fid = d.get("label_fidelity")
    if fid:
        ious = " / ".join(f"{c} {_pct(v)}" for c, v in (fid.get("iou") or {}).items())
        lines.append(f"Generated labels against the twin's truth (labels_report.json, valid pixels): IoU(%) "
                     f"{ious or '–'}, mIoU {_pct(fid.get('miou'))} % (pixel agreement "
                     f"{_pct(fid.get('agreement'))} %, which ground dominates), coverage {_pct(fid.get('coverage'))} %.")
    return lines + [""]


def _time_section(study: Study) -> list[str]:
    lines = ["## Hardware and wall time", ""]
    machines = []
    for s in study.steps:
        m = s.get("machine")
        if m and m not in machines:
            machines.append(m)
    lines += [f"- {_machine_text(m)}" for m in machines] or ["- no run recorded yet"]
    runs = [r for res in study.configs.values() for r in res.runs]
    if runs:
        lines += ["", "| Run | Seed | mIoU(%) | Wall time |", "|---|---:|---:|---:|"]
        lines += [f"| {row_label(r.config)} | {r.seed} | {_pct(r.doc.get('miou'))} | {_hms(r.info.get('wall_s'))} |"
                  for r in runs]
    by_kind: dict[str, float] = {}
    for s in study.steps:
        by_kind[s.get("kind", "?")] = by_kind.get(s.get("kind", "?"), 0.0) + float(s["wall_s"])
    total = sum(by_kind.values())
    parts = ", ".join(f"{k} {_hms(v)}" for k, v in sorted(by_kind.items()))
    lines += ["", f"Total wall time {_hms(total)}" + (f" ({parts})" if parts else "") + ".", ""]
    return lines
