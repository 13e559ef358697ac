#!/usr/bin/env python
"""Sparse submanifold 3x3x3 conv (``ross.models.sparse``) vs dense ``conv3d`` of the same layer, and
Cylinder3D-small inference throughput (issue 10).

For each grid the same random active sites (``--density``) and weights feed both layers; the
table gives the median forward+backward time over ``--repeats`` (rule book cached, as inside a
network; building it is a separate column) and the peak memory of one forward+backward: on CUDA
``torch.cuda.max_memory_allocated``, on CPU the peak of the bytes allocated net of frees as
``torch.profiler`` (``profile_memory=True``) records them (torch's CPU allocations are invisible
to ``tracemalloc``). Then Cylinder3D-small
(``conf/lidar_model/cylinder3d_small.yaml``) inference points/s on a random cloud.

    python benchmarks/bench_sparse_conv.py [--device cpu|cuda] [--threads 1] [--channels 16]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import torch
import torch.nn.functional as F

from ross.analysis.model_zoo import peak_memory_bytes
from ross.models.sparse import SparseTensor, SubMConv3d

# (grid, pattern): "random" = independent sites at --density; "surface" = a smooth height field, one
# site per (i, j) column (1/D of the grid, ~9 neighbours per site, like a LIDAR ground surface)
CASES = [((128, 128, 16), "random"), ((64, 64, 16), "random"), ((128, 128, 16), "surface")]


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def make_case(shape: tuple[int, int, int], pattern: str, density: float, channels: int, device: torch.device,
              seed: int = 0) -> tuple[SparseTensor, SubMConv3d]:
    """Sites (see ``CASES``) with random features on one scan, and a C->C 3x3x3 submanifold layer."""
    g = torch.Generator().manual_seed(seed)
    if pattern == "random":
        mask = torch.rand(1, *shape, generator=g) < density
    else:
        i, j = torch.meshgrid(torch.arange(shape[0]), torch.arange(shape[1]), indexing="ij")
        k = (shape[2] / 2 + shape[2] / 5 * torch.sin(i / 10) * torch.cos(j / 13)).long()
        mask = torch.zeros(1, *shape, dtype=torch.bool)
        mask[0, i, j, k] = True
    coords = mask.nonzero()
    feats = torch.randn(coords.shape[0], channels, generator=g)
    torch.manual_seed(seed)
    return (SparseTensor(feats.to(device), coords.to(device), shape, 1),
            SubMConv3d(channels, channels, 3).to(device))


def sparse_step(x: SparseTensor, conv: SubMConv3d) -> None:
    f = x.features.detach().requires_grad_(True)
    conv(x.replace_feature(f)).features.square().sum().backward()


def dense_step(x: torch.Tensor, conv: SubMConv3d) -> None:
    xd = x.detach().requires_grad_(True)
    F.conv3d(xd, conv.weight.permute(4, 3, 0, 1, 2), conv.bias, padding=1).square().sum().backward()


def peak_memory(kind: str, x: SparseTensor, conv: SubMConv3d, dense: torch.Tensor, device: torch.device) -> int:
    """Peak bytes of one forward+backward beyond what the inputs (and the cached rule book) hold."""
    step = (lambda: sparse_step(x, conv)) if kind == "sparse" else (lambda: dense_step(dense, conv))
    return peak_memory_bytes(step, device)


def timed(fn, repeats: int, device: torch.device) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        sync(device)
        t = time.perf_counter()
        fn()
        sync(device)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def conv_rows(args: argparse.Namespace, device: torch.device) -> list[str]:
    rows = []
    for shape, pattern in CASES:
        x, conv = make_case(shape, pattern, args.density, args.channels, device)
        dense = x.dense()
        n = x.features.shape[0]

        def build() -> None:
            x.cache.clear()
            conv(x)

        t_rules = timed(build, args.repeats, device)
        conv(x)  # cached from here on
        t_sparse = timed(lambda: sparse_step(x, conv), args.repeats, device)
        t_dense = timed(lambda: dense_step(dense, conv), args.repeats, device)
        m_sparse = peak_memory("sparse", x, conv, dense, device)
        m_dense = peak_memory("dense", x, conv, dense, device)
        pairs = x.cache[("subm", (3, 3, 3), (1, 1, 1))].num_pairs()
        rows.append(f"| {'x'.join(map(str, shape))} {pattern} | {n} ({100 * n / (shape[0] * shape[1] * shape[2]):.1f} %) "
                    f"| {pairs / n:.1f} | {1e3 * t_rules:.1f} | {1e3 * t_sparse:.1f} | {1e3 * t_dense:.1f} "
                    f"| {t_dense / t_sparse:.1f}x | {m_sparse / 2**20:.1f} | {m_dense / 2**20:.1f} |")
    return rows


def cylinder_row(args: argparse.Namespace, device: torch.device) -> str:
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    from ross.config import CONF_DIR, HYDRA_VERSION_BASE

    with initialize_config_dir(config_dir=str(CONF_DIR / "lidar_model"), **HYDRA_VERSION_BASE):
        cfg = compose("cylinder3d_small", ["num_classes=8"])
    torch.manual_seed(0)
    net = instantiate(cfg).to(device).eval()
    g = torch.Generator().manual_seed(1)
    n = args.points
    r, a = 30 * torch.rand(n, generator=g).sqrt(), 2 * torch.pi * torch.rand(n, generator=g)
    pts = torch.stack([r * a.cos(), r * a.sin(), -2 + 3 * torch.rand(n, generator=g), torch.rand(n, generator=g)], 1)
    pts, batch = pts.to(device), torch.zeros(n, dtype=torch.long, device=device)
    with torch.no_grad():
        t = timed(lambda: net(pts, batch), args.repeats, device)
        cells = net.voxelize(pts, batch, 1)[0].features.shape[0]
    return (f"Cylinder3D-small inference (grid {list(cfg.grid_size)}, init_size {cfg.init_size}): {n} points, "
            f"{cells} cells: {1e3 * t:.0f} ms/scan = {n / t:,.0f} points/s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    ap.add_argument("--threads", type=int, default=1, help="torch intra-op threads (CPU)")
    ap.add_argument("--channels", type=int, default=16)
    ap.add_argument("--density", type=float, default=0.02)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--points", type=int, default=20000, help="points of the Cylinder3D-small scan")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    print(f"{platform.processor() or platform.machine()}, torch {torch.__version__}, device {device}, "
          f"{torch.get_num_threads()} thread(s), C={args.channels}, density {args.density}")
    print("| grid | active sites | pairs/site | rule book ms | sparse fwd+bwd ms | dense fwd+bwd ms | speed-up "
          "| sparse peak MiB | dense peak MiB |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for row in conv_rows(args, device):
        print(row, flush=True)
    print(cylinder_row(args, device))


if __name__ == "__main__":
    main()
