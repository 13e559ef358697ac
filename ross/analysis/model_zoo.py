"""The model zoo's table: each radar model config's cost (parameters, FLOPs, latency, throughput,
peak memory) at the data's input size, joined with the quality of the trained runs found.

Cost (:func:`measure_cost`): trainable parameters; FLOPs of one sample's forward pass from
``torch.utils.flop_counter.FlopCounterMode`` (a multiply-add counts 2); the median CPU latency at
batch 1 and the throughput at batch 8 over timed forward passes after warm-up, in eval mode
without gradients, with the stated torch thread count; the peak bytes allocated during one batch-1
forward pass (``torch.profiler`` memory events on CPU, ``max_memory_allocated`` on CUDA).

Quality (:func:`run_quality`): every ``results.json`` under a runs folder whose config names a
model, input and class set; runs of one (model, input, classes) are its seeds, summarised as
mean ± std of mIoU (and per-class IoU), separately per data folder (runs on other data are not
averaged together). A run's model is the zoo config whose composed node equals
the run's ``config.model`` (its ``checkpoint`` key aside).
"""

from __future__ import annotations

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

from ross.config import CONF_DIR, compose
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
    """The trained runs of one (model, input, classes): their mIoU and per-class IoU over seeds."""

    model: str
    input: str
    classes: str
    data: str
    miou: list[float] = field(default_factory=list)
    iou: dict[str, list[float]] = field(default_factory=dict)

    @staticmethod
    def _mean_std(values: Sequence[float]) -> tuple[float, float]:
        return statistics.fmean(values), (statistics.stdev(values) if len(values) > 1 else 0.0)

    def summary(self) -> dict[str, Any]:
        """``{"n", "miou": (mean, std), "iou": {class: (mean, std)}}``."""
        return {"n": len(self.miou), "miou": self._mean_std(self.miou),
                "iou": {k: self._mean_std(v) for k, v in self.iou.items()}}


def _strip(node: Mapping[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in node.items() if k != "checkpoint"}


def _data_key(cfg: Mapping[str, Any]) -> str:
    """A run's data folder, relative to the checkout it ran from (``paths.root_dir``) when inside it, so
    runs of one folder group together whichever clone or worktree made them, and no machine path is kept."""
    root = Path(str(cfg["data"]["root"]))
    base = (cfg.get("paths") or {}).get("root_dir")
    if base and root.is_absolute() and root.is_relative_to(str(base)):
        return root.relative_to(str(base)).as_posix()
    return str(root)


def run_quality(runs_dir: str | Path, models: Iterable[str] | None = None) -> list[RunQuality]:
    """The trained runs under ``runs_dir`` grouped by (model, input, classes) (module docstring)."""
    names = list(models) if models is not None else model_configs()
    nodes: dict[tuple[str, str], dict[tuple[str, str], dict]] = {}
    groups: dict[tuple[str, str, str, str], RunQuality] = {}
    for path in sorted(Path(runs_dir).rglob("results.json")):
        try:
            doc = json.loads(path.read_text())
            cfg = doc["config"]
            key_ic = (str(cfg["input"]["name"]), str(cfg["classes"]["name"]))
            run_model = _strip(cfg["model"])
            data = _data_key(cfg)
        except (OSError, ValueError, KeyError, TypeError):
            continue  # a baseline, a LIDAR run or a foreign file: not a radar model run
        if key_ic not in nodes:
            nodes[key_ic] = {}
            for name in names:
                nodes[key_ic][name] = _strip(model_node(name, *key_ic))
        match = next((n for n, node in nodes[key_ic].items() if node == run_model), None)
        if match is None:
            continue
        q = groups.setdefault((match, *key_ic, data), RunQuality(match, *key_ic, data))
        q.miou.append(float(doc["miou"]))
        for cls, v in (doc.get("iou") or {}).items():
            if v is not None:
                q.iou.setdefault(cls, []).append(float(v))
    return list(groups.values())


def zoo_rows(costs: Sequence[ModelCost], quality: Sequence[RunQuality], input_name: str,
             classes: str) -> list[dict[str, Any]]:
    """Per model, its cost beside each group of its runs with ``input_name`` / ``classes`` (one row
    per data folder), or alone when it has none."""
    rows = []
    for c in costs:
        groups = [q for q in quality if q.model == c.model and q.input == input_name and q.classes == classes]
        for q in groups or [None]:
            row = asdict(c)
            s = q.summary() if q is not None else None
            row.update({"input": input_name, "classes": classes, "data": q.data if q else None,
                        "runs": s["n"] if s else 0, "miou_mean": s["miou"][0] if s else None,
                        "miou_std": s["miou"][1] if s else None,
                        **{f"iou_{k}": v[0] for k, v in (s["iou"] if s else {}).items()}})
            rows.append(row)
    return rows


def _runs(row: Mapping[str, Any]) -> str:
    if not row["runs"]:
        return "0"
    return f"{row['runs']} (`{Path(row['data']).parent.name}/{Path(row['data']).name}`)"


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The zoo table in Markdown (mmsegmentation's model-zoo style)."""
    head = ("| model | input | classes | params (M) | GFLOPs | CPU latency b1 (ms) | throughput b8 (/s) | "
            "peak MiB | runs (data) | mIoU (mean ± std) |\n|---|---|---|---:|---:|---:|---:|---:|---|---:|")
    lines = [head]
    for r in rows:
        miou = "—" if r["miou_mean"] is None else f"{100 * r['miou_mean']:.2f}"
        if r["miou_mean"] is not None and int(r.get("runs") or 0) > 1:  # one run has no spread to show
            miou += f" ± {100 * r['miou_std']:.2f}"
        lines.append(f"| {r['model']} | {r['input']} | {r['classes']} | {r['params'] / 1e6:.2f} | {r['gflops']:.2f} | "
                     f"{r['latency_ms']:.1f} | {r['throughput']:.1f} | {r['peak_mib']:.1f} | {_runs(r)} | {miou} |")
    return "\n".join(lines) + "\n"
