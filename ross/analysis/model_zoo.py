"""The model zoo's table: each radar model config's cost (parameters, FLOPs, latency, throughput,
peak memory) at the data's input size, joined with the quality of the trained runs found.

Cost (:func:`measure_cost`): trainable parameters; FLOPs of one sample's forward pass from
``torch.utils.flop_counter.FlopCounterMode`` (a multiply-add counts 2); the median CPU latency at
batch 1 and the throughput at batch 8 over timed forward passes after warm-up, in eval mode
without gradients, with the stated torch thread count; the peak bytes allocated during one batch-1
forward pass (``torch.profiler`` memory events on CPU, ``max_memory_allocated`` on CUDA).

Quality (:func:`run_quality`): every ``results.json`` under a runs folder whose config names a
model, input and class set; runs of one (model, input, classes) are its seeds, summarised as
mean ± std of mIoU and of per-class IoU, separately per data folder and per training recipe (runs
on other data, or trained another way, are not averaged together). A run's model is the zoo config
whose composed node equals the run's ``config.model`` (its ``checkpoint`` key aside); its recipe
is :func:`recipe_id` of everything else that shapes the trained model. Baseline runs (``ross
baseline``'s results.json) found there become rows of their own (:func:`baseline_quality`).
"""

from __future__ import annotations

import hashlib
import json
import statistics
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf
from torch import nn
from torch.utils.flop_counter import FlopCounterMode

from ross.config import CONF_DIR, compose, project_root
from ross.errors import RossConfigError


def model_configs() -> list[str]:
    """The names of ``conf/model/*.yaml``."""
    return sorted(p.stem for p in (CONF_DIR / "model").glob("*.yaml"))


def model_node(model: str, input_name: str, classes: str) -> dict[str, Any]:
    """The resolved ``model`` node of ``train.py model=<model> input=<input> classes=<classes>``
    (a fresh copy; each composition is done once per process)."""
    if model not in model_configs():
        raise RossConfigError(f"model {model!r}: no conf/model/{model}.yaml; models: {', '.join(model_configs())}")
    return json.loads(_model_node_json(model, input_name, classes))


@lru_cache(maxsize=256)
def _model_node_json(model: str, input_name: str, classes: str) -> str:
    cfg = compose("train", [f"model={model}", f"input={input_name}", f"classes={classes}", "data.root=unused"])
    return json.dumps(OmegaConf.to_container(cfg.model, resolve=True))


@dataclass
class ModelCost:
    """What running a model costs at one input size (see the module docstring for the method)."""

    model: str
    in_channels: int
    size_px: int
    params: int
    gflops: float
    latency_ms: float
    throughput: float
    peak_mib: float
    device: str
    threads: int


def peak_memory_bytes(step: Callable[[], Any], device: torch.device) -> int:
    """Peak bytes allocated (net of frees) while ``step()`` runs, beyond what was held before."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)
        torch.cuda.reset_peak_memory_stats(device)
        base = torch.cuda.memory_allocated(device)
        step()
        torch.cuda.synchronize(device)
        return torch.cuda.max_memory_allocated(device) - base
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU], profile_memory=True) as prof:
        step()
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "trace.json"
        prof.export_chrome_trace(str(path))
        events = json.loads(path.read_text())["traceEvents"]
    return max((e["args"]["Total Allocated"] for e in events if e.get("name") == "[memory]"), default=0)


def _median_seconds(fn: Callable[[], Any], repeats: int, device: torch.device) -> float:
    times = []
    for _ in range(repeats):
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        t0 = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


@torch.no_grad()
def measure_cost(net: nn.Module, name: str, *, in_channels: int, size_px: int, device: str = "cpu",
                 threads: int = 1, warmup: int = 2, repeats: int = 5, batch: int = 8) -> ModelCost:
    """:class:`ModelCost` of ``net`` on ``(B, in_channels, size_px, size_px)`` inputs (with ``threads``
    torch threads; the process's setting is restored afterwards)."""
    before = torch.get_num_threads()
    torch.set_num_threads(int(threads))
    try:
        return _measure(net, name, in_channels=in_channels, size_px=size_px, device=device, threads=threads,
                        warmup=warmup, repeats=repeats, batch=batch)
    finally:
        torch.set_num_threads(before)


def _measure(net: nn.Module, name: str, *, in_channels: int, size_px: int, device: str, threads: int, warmup: int,
             repeats: int, batch: int) -> ModelCost:
    dev = torch.device(device)
    net = net.to(dev).eval()
    one = torch.randn(1, in_channels, size_px, size_px, device=dev)
    many = torch.randn(batch, in_channels, size_px, size_px, device=dev)
    params = sum(p.numel() for p in net.parameters() if p.requires_grad)
    with FlopCounterMode(display=False) as counter:
        net(one)
    for _ in range(warmup):
        net(one)
        net(many)
    latency = _median_seconds(lambda: net(one), repeats, dev)
    throughput = batch / _median_seconds(lambda: net(many), repeats, dev)
    peak = peak_memory_bytes(lambda: net(one), dev)
    return ModelCost(model=name, in_channels=in_channels, size_px=size_px, params=params,
                     gflops=counter.get_total_flops() / 1e9, latency_ms=1e3 * latency, throughput=throughput,
                     peak_mib=peak / 2**20, device=str(dev), threads=int(threads))


@dataclass
class RunQuality:
    """The runs of one (model, input, classes, data, recipe): their mIoU and per-class IoU over seeds.
    A baseline's group has ``model`` ``"baseline: <kind>"``, ``input`` ``None``, no seeds, and for
    ``recipe`` what it was scored against (``label`` or ``truth``)."""

    model: str
    input: str | None
    classes: str
    data: str
    recipe: str | None = None
    seeds: list[int] = field(default_factory=list)
    miou: list[float] = field(default_factory=list)
    iou: dict[str, list[float]] = field(default_factory=dict)

    @staticmethod
    def _mean_std(values: Sequence[float]) -> tuple[float, float]:
        return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)

    def add(self, doc: Mapping[str, Any], seed: int | None) -> None:
        """Count one results.json (``doc``) of this group."""
        self.miou.append(float(doc["miou"]))
        if seed is not None:
            self.seeds.append(int(seed))
        for cls, v in (doc.get("iou") or {}).items():
            if v is not None:
                self.iou.setdefault(cls, []).append(float(v))

    def summary(self) -> dict[str, Any]:
        """``{"n", "seeds", "miou": (mean, std), "iou": {class: (mean, std)}}``."""
        return {"n": len(self.miou), "seeds": sorted(self.seeds), "miou": self._mean_std(self.miou),
                "iou": {k: self._mean_std(v) for k, v in self.iou.items()}}


#: the parts of a training run's config that make it a different recipe (beside model, input,
#: classes and the data folder); within ``data`` every key but these is recipe
_RECIPE_KEYS = ("data", "task", "optimizer", "scheduler", "trainer", "compile")
_TRAINER_RECIPE = ("max_steps", "max_epochs", "precision", "accumulate_grad_batches", "gradient_clip_val")
_DATA_NOT_RECIPE = ("root", "generate", "num_workers", "pin_memory", "seed", "transform_on", "input", "classes")


def recipe_id(cfg: Mapping[str, Any]) -> str:
    """A short fingerprint (6 hex digits) of how a run was trained: its data options (augmentation,
    target, splits, batch size, ...), loss, optimizer, schedule, length and precision; not its seed,
    model, input, class set, data folder, paths, loader workers or logging (the zoo's table keys
    and what does not change the model). Runs with equal ids are seeds of one recipe."""
    node: dict[str, Any] = {k: cfg.get(k) for k in _RECIPE_KEYS}
    if isinstance(node["data"], Mapping):
        node["data"] = {k: v for k, v in node["data"].items() if k not in _DATA_NOT_RECIPE}
    if isinstance(node["trainer"], Mapping):
        node["trainer"] = {k: node["trainer"].get(k) for k in _TRAINER_RECIPE}
    return hashlib.sha1(json.dumps(node, sort_keys=True, default=str).encode()).hexdigest()[:6]


def _strip(node: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in node.items() if k != "checkpoint"}


def _data_key(cfg: Mapping[str, Any]) -> str:
    """A run's data folder, relative to the checkout it ran from (``paths.root_dir``; for a run that names
    none, like a baseline, this checkout) when inside it, so runs of one folder group together whichever
    clone or worktree made them, and no machine path is kept."""
    data = cfg["data"]
    root = Path(str(data["root"] if isinstance(data, Mapping) else data))  # a baseline's is the folder itself
    base = (cfg.get("paths") or {}).get("root_dir") or str(project_root())  # a baseline names no checkout
    if base and root.is_absolute() and root.is_relative_to(str(base)):
        return root.relative_to(str(base)).as_posix()
    return str(root)


def run_quality(runs_dir: str | Path, models: Iterable[str] | None = None) -> list[RunQuality]:
    """The trained runs under ``runs_dir`` grouped by (model, input, classes, data, recipe), then the
    baseline runs there (module docstring)."""
    names = list(models) if models is not None else model_configs()
    nodes: dict[tuple[str, str], dict[str, dict]] = {}
    groups: dict[tuple[str, str | None, str, str, str | None], RunQuality] = {}
    for path in sorted(Path(runs_dir).rglob("results.json")):
        try:
            doc = json.loads(path.read_text())
            cfg = doc["config"]
            if "baseline" in cfg:
                key = (f"baseline: {cfg['baseline']}", None, str(cfg["classes"]["name"]), _data_key(cfg),
                       str(cfg.get("eval_target") or "label"))
                groups.setdefault(key, RunQuality(*key)).add(doc, None)
                continue
            key_ic = (str(cfg["input"]["name"]), str(cfg["classes"]["name"]))
            run_model = _strip(cfg["model"])
            data = _data_key(cfg)
        except (OSError, ValueError, KeyError, TypeError):
            continue  # a LIDAR run or a foreign file: not a radar model run
        if key_ic not in nodes:
            nodes[key_ic] = {name: _strip(model_node(name, *key_ic)) for name in names}
        match = next((n for n, node in nodes[key_ic].items() if node == run_model), None)
        if match is None:
            continue
        key = (match, *key_ic, data, recipe_id(cfg))
        groups.setdefault(key, RunQuality(*key)).add(doc, cfg.get("seed"))
    return list(groups.values())


def _quality_columns(q: RunQuality | None) -> dict[str, Any]:
    s = q.summary() if q is not None else None
    row: dict[str, Any] = {"data": q.data if q else None, "recipe": q.recipe if q else None,
                           "runs": s["n"] if s else 0, "seeds": " ".join(map(str, s["seeds"])) if s else "",
                           "miou_mean": s["miou"][0] if s else None, "miou_std": s["miou"][1] if s else None}
    for k, (mean, std) in (s["iou"] if s else {}).items():
        row[f"iou_{k}"], row[f"iou_{k}_std"] = mean, std
    return row


def zoo_rows(costs: Sequence[ModelCost], quality: Sequence[RunQuality], input_name: str,
             classes: str) -> list[dict[str, Any]]:
    """Per model, its cost beside each group of its runs with ``input_name`` / ``classes`` (one row
    per data folder and recipe), or alone when it has none; then the baselines of ``classes``."""
    rows = []
    for c in costs:
        groups = [q for q in quality if q.model == c.model and q.input == input_name and q.classes == classes]
        for q in groups or [None]:
            rows.append(asdict(c) | {"input": input_name, "classes": classes} | _quality_columns(q))
    for q in quality:
        if q.input is None and q.classes == classes:
            rows.append({"model": q.model, "input": None, "classes": classes} | _quality_columns(q))
    return rows


def _runs(row: Mapping[str, Any]) -> str:
    if not row["runs"]:
        return "0"
    data = f"`{Path(row['data']).parent.name}/{Path(row['data']).name}`"
    if row.get("input") is None:  # a baseline: no seeds; its recipe is what it was scored against
        return f"{row['runs']} ({data}, {row['recipe']})"
    return f"{row['runs']} (seeds {row['seeds'].replace(' ', ', ')}; {data}, recipe `{row['recipe']}`)"


def _percent(mean: float | None, std: float | None, runs: int) -> str:
    if mean is None:
        return "—"
    return f"{100 * mean:.2f}" + (f" ± {100 * std:.2f}" if runs > 1 else "")  # one run has no spread to show


def _cost(row: Mapping[str, Any], key: str, scale: float, digits: int) -> str:
    return "–" if row.get(key) is None else f"{row[key] * scale:.{digits}f}"


def class_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The class names of the rows' per-class IoU, in their order."""
    names: dict[str, None] = {}
    for r in rows:
        names.update({k[4:]: None for k in r if k.startswith("iou_") and not k.endswith("_std")})
    return list(names)


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The zoo table in Markdown (mmsegmentation's model-zoo style): cost, runs, IoU per class and mIoU
    (mean ± std over seeds, %); a baseline row has no cost."""
    names = class_columns(rows)
    device = next((r["device"] for r in rows if r.get("device")), "cpu")
    head = (f"| model | input | classes | params (M) | GFLOPs | {device} latency b1 (ms) | throughput b8 (/s) | "
            "peak MiB | runs (seeds; data, recipe) | " + "".join(f"IoU {n} (%) | " for n in names) + "mIoU (%) |\n"
            "|---|---|---|---:|---:|---:|---:|---:|---|" + "---:|" * (len(names) + 1))
    lines = [head]
    for r in rows:
        runs = int(r.get("runs") or 0)
        ious = "".join(f"{_percent(r.get(f'iou_{n}'), r.get(f'iou_{n}_std'), runs)} | " for n in names)
        lines.append(f"| {r['model']} | {r['input'] or '–'} | {r['classes']} | {_cost(r, 'params', 1e-6, 2)} | "
                     f"{_cost(r, 'gflops', 1, 2)} | {_cost(r, 'latency_ms', 1, 1)} | {_cost(r, 'throughput', 1, 1)} | "
                     f"{_cost(r, 'peak_mib', 1, 1)} | {_runs(r)} | {ious}{_percent(r['miou_mean'], r['miou_std'], runs)} |")
    return "\n".join(lines) + "\n"
