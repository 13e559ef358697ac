"""PNG previews of a twin sequence (matplotlib, Agg): the world's semantic map with the
trajectory, a radar Cartesian image beside its truth labels, a LIDAR sweep coloured by class."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ross.fileio import make_dir
from ross.sensors.navtech import PolarToCartesian
from ross.sensors.twin_folder import TwinFolder
from ross.sim.config import sequence_names
from ross.sim.sequence import build_sequence_world
from ross.taxonomy import colour_table


def semantic_map(world) -> np.ndarray:
    """``(H, W, 3)`` uint8 top view (raster grid): ground material, objects over it, shaded relief."""
    ras, ter = world.raster, world.terrain
    ny, nx = ras.top.shape
    yy, xx = np.mgrid[0:ny, 0:nx]
    x, y = ras.x0 + xx * ras.res, ras.y0 + yy * ras.res
    ids = ter.material_at(x, y)
    has = np.isfinite(ras.top)
    ids = np.where(has, ras.label, ids)
    rgb = colour_table()[ids].astype(np.float32)
    n = ter.normal_at(x, y)
    shade = np.clip(0.75 + 0.8 * (n[..., 0] * -0.5 + n[..., 1] * 0.5), 0.5, 1.2)
    return np.clip(rgb * shade[..., None], 0, 255).astype(np.uint8)


def write_previews(cfg: Any, seq_dir: Path, out_dir: Path) -> list[Path]:
    """Write ``world.png``, ``radar.png`` and ``lidar.png`` for the sequence in ``seq_dir``."""
    import matplotlib

    matplotlib.use("Agg")
    make_dir(out_dir, "preview folder")
    seq = TwinFolder(seq_dir)
    index = sequence_names(cfg).index(seq_dir.name)
    world, _, _, _ = build_sequence_world(cfg, int(cfg.seed), index)
    return [_world_png(seq, world, out_dir / "world.png"), _radar_png(seq, out_dir / "radar.png"),
            _lidar_png(seq, out_dir / "lidar.png")]


def _world_png(seq: TwinFolder, world: Any, path: Path) -> Path:
    """The world's semantic map with the base trajectory (white) over it."""
    import matplotlib.pyplot as plt

    _, T_wb = seq.truth_poses("base")
    img = semantic_map(world)
    ras = world.raster
    ext = [ras.x0, ras.x0 + img.shape[1] * ras.res, ras.y0, ras.y0 + img.shape[0] * ras.res]
    fig, ax = plt.subplots(figsize=(8, 8))
    ax.imshow(img, origin="lower", extent=ext, interpolation="nearest")
    ax.plot(T_wb[:, 0, 3], T_wb[:, 1, 3], "w-", lw=2)
    ax.plot(T_wb[:1, 0, 3], T_wb[:1, 1, 3], "wo")
    ax.set_title(f"{seq.name}: {world.scene_type} world, semantic map + trajectory (white)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def _radar_png(seq: TwinFolder, path: Path) -> Path:
    """The middle radar scan (Cartesian) beside its truth labels."""
    import matplotlib.pyplot as plt

    lut = colour_table() / 255.0
    grid = seq.meta["truth_grid"]
    stamp = int(seq.radar_stamps_us[len(seq.radar_stamps_us) // 2])
    cart = PolarToCartesian(int(grid["size_px"]), float(grid["resolution_m"]))(seq.read_radar(stamp))
    lab = seq.read_truth_radar_label(stamp)
    half = grid["size_px"] * grid["resolution_m"] / 2
    e = [half, -half, -half, half]  # y left..right, x bottom..top: forward is up, left is left
    fig, axs = plt.subplots(1, 2, figsize=(14, 6.2))
    fig.subplots_adjust(wspace=0.35)
    im = axs[0].imshow(cart, cmap="gray", vmin=5000, vmax=40000, extent=e)
    axs[0].set_title(f"radar (Cartesian, 16-bit) {stamp}")
    fig.colorbar(im, ax=axs[0], fraction=0.046)
    axs[1].imshow(lut[lab], extent=e, interpolation="nearest")
    axs[1].set_title("truth radar labels (RELLIS-3D colours)")
    for a in axs:
        a.set_xlabel("y [m] (left is left)")
        a.set_ylabel("x [m] (forward is up)")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def _lidar_png(seq: TwinFolder, path: Path) -> Path:
    """The middle LIDAR sweep by class: top view and organised range image."""
    import matplotlib.pyplot as plt

    lut = colour_table() / 255.0
    lid = seq.read_lidar(int(seq.lidar_stamps_us[len(seq.lidar_stamps_us) // 2]))
    m = lid.returns()
    cols = int(seq.calib.lidar["columns"])
    fig, axs = plt.subplots(2, 1, figsize=(12, 13), gridspec_kw={"height_ratios": [3, 1]})
    p = lid.points[m]
    axs[0].scatter(-p[:, 1], p[:, 0], s=0.3, c=lut[lid.labels[m]])
    axs[0].set_xlim(-40, 40)
    axs[0].set_ylim(-40, 40)
    axs[0].set_aspect("equal")
    axs[0].set_title(f"lidar sweep {lid.stamp_us} by class (top view, lidar frame; x up, y left)")
    axs[1].imshow(lut[lid.labels.reshape(-1, cols)], aspect="auto", interpolation="nearest")
    axs[1].set_title("organised range image by class (rows = beams, no return = black)")
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path
