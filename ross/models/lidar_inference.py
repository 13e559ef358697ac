"""A trained LIDAR segmentation checkpoint as a point labeller: ``points (N, 4) -> (N,) RELLIS-3D ids``.

:func:`load_point_labeller` reads a checkpoint written by ``train_lidar.py``
(:class:`~ross.tasks.lidar_segmentation.LidarSegTask`), whose hyper-parameters carry what inference
needs: ``net_config`` (the network's builder config, ``num_classes`` included), ``class_names``,
``rellis_ids`` (training id -> RELLIS-3D id; a merged class such as cls3's ``obstacles`` is written
as its most frequent member in the training split, e.g. tree) and ``intensity_scale``.

Points are in the lidar frame (m) with the raw intensity of the recording (the labeller applies the
training's ``intensity_scale``). No-return rows (all-zero xyz) and non-finite points are not fed to
the network and get void (0). Points beyond the network's radial range (its grid's ``rho_range``)
get void too by default (``beyond_grid="void"``): the network clips them onto its outermost ring of
cells, whose label a far point only borrows, and in label generation such points would vote in
voxels that nearer, better-labelled sweeps also see. ``beyond_grid="clip"`` labels them anyway (what
the network does in training). Heights outside ``z_range`` are always clipped.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ross.errors import RossConfigError
from ross.progress import bar_callback
from ross.models.segmentation import load_net_checkpoint, read_checkpoint
from ross.taxonomy import RELLIS_IDS
from ross.utils.instantiate import instantiate

#: the RELLIS-3D id of points not fed to the network (no return, non-finite)
VOID_ID = 0

Progress = Callable[[int, int], None]


class CheckpointLabeller:
    """A point network in eval mode that labels sweeps with RELLIS-3D ids.

    Args:
        net: ``(points (N, F), batch (N,)) -> (N, K)`` logits.
        rellis_ids: ``(K,)`` RELLIS-3D id of each training class.
        intensity_scale: factor on the intensity column (as in training).
        batch_size: sweeps per forward pass when several are given.
        device: torch device of the network.
        progress: a ``(done, total)`` callback after each batch of sweeps, or None.
        beyond_grid: ``void`` (points farther than the network's ``grid.hi[0]`` get void) or ``clip``.
    """

    def __init__(self, net: torch.nn.Module, rellis_ids: Sequence[int], *, intensity_scale: float = 1.0,
                 batch_size: int = 1, device: str | torch.device = "cpu", progress: Progress | None = None,
                 beyond_grid: str = "void") -> None:
        if int(batch_size) < 1:
            raise RossConfigError(f"lidar labeller batch_size={batch_size!r}; expected a positive integer")
        if beyond_grid not in ("void", "clip"):
            raise RossConfigError(f"lidar labeller beyond_grid={beyond_grid!r}; expected 'void' or 'clip'")
        grid = getattr(net, "grid", None)
        self.max_rho = float(grid.hi[0]) if beyond_grid == "void" and grid is not None else np.inf
        self.device = torch.device(device)
        self.net = net.to(self.device).eval()
        self.table = np.asarray(rellis_ids, dtype=np.uint16)
        self.intensity_scale = float(intensity_scale)
        self.batch_size = int(batch_size)
        self.progress = progress
        self.in_features = int(getattr(net, "in_features", 4))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """``(N,) uint16`` RELLIS-3D ids of one sweep ``points (N, >=4)`` float32."""
        return self.label_sweeps([points])[0]

    def label_sweeps(self, sweeps: Sequence[np.ndarray]) -> list[np.ndarray]:
        """RELLIS-3D ids of each sweep, ``batch_size`` sweeps per forward pass."""
        out: list[np.ndarray] = []
        for start in range(0, len(sweeps), self.batch_size):
            out += self._label_batch(sweeps[start:start + self.batch_size])
            if self.progress is not None:
                self.progress(len(out), len(sweeps))
        return out

    @torch.no_grad()
    def _label_batch(self, sweeps: Sequence[np.ndarray]) -> list[np.ndarray]:
        keep, feats = [], []
        for pts in sweeps:
            pts = np.asarray(pts, dtype=np.float32)
            if pts.ndim != 2 or pts.shape[1] < self.in_features:
                raise RossConfigError(f"lidar labeller: points of shape {pts.shape}; expected (N, {self.in_features})")
            ok = np.all(np.isfinite(pts[:, :self.in_features]), axis=1) & np.any(pts[:, :3] != 0, axis=1)
            ok &= np.hypot(pts[:, 0], pts[:, 1]) <= self.max_rho
            x = pts[ok, :self.in_features].copy()
            if self.in_features > 3:
                x[:, 3] *= self.intensity_scale
            keep.append(ok)
            feats.append(x)
        counts = torch.tensor([len(f) for f in feats])
        labels = [np.full(len(ok), VOID_ID, dtype=np.uint16) for ok in keep]
        if int(counts.sum()) == 0:
            return labels
        points = torch.from_numpy(np.concatenate(feats)).to(self.device)
        batch = torch.repeat_interleave(torch.arange(len(feats)), counts).to(self.device)
        pred = self.net(points, batch).argmax(1).cpu().numpy()
        for lab, ok, part in zip(labels, keep, np.split(pred, np.cumsum(counts.numpy())[:-1])):
            lab[ok] = self.table[part]
        return labels


def checkpoint_metadata(path: str | Path, ckpt: Any) -> dict[str, Any]:
    """The labeller's part of a LIDAR checkpoint's hyper-parameters; a clear error when absent."""
    hp = ckpt.get("hyper_parameters") if isinstance(ckpt, dict) else None
    missing = [k for k in ("net_config", "rellis_ids", "class_names") if not (hp or {}).get(k)]
    if missing:
        raise RossConfigError(f"checkpoint {path}: no {', '.join(missing)} in its hyper-parameters "
                              "(not a LIDAR segmentation checkpoint of train_lidar.py?)")
    ids = [int(i) for i in hp["rellis_ids"]]
    if len(ids) != len(hp["class_names"]) or not set(ids) <= set(RELLIS_IDS):
        raise RossConfigError(f"checkpoint {path}: rellis_ids {ids} are not one RELLIS-3D id per class "
                              f"of {list(hp['class_names'])}")
    return {"net_config": dict(hp["net_config"]), "rellis_ids": ids, "class_names": list(hp["class_names"]),
            "intensity_scale": float(hp.get("intensity_scale", 1.0))}


def load_point_labeller(ckpt: str | Path | None, *, batch_size: int = 1, device: str = "cpu",
                        progress: bool | Progress = False, threads: int | None = None,
                        beyond_grid: str = "void") -> CheckpointLabeller:
    """The point labeller of a ``train_lidar.py`` checkpoint (see the module docstring).

    Args:
        ckpt: the ``.ckpt`` file (best or last of a run's ``checkpoints/``).
        batch_size: sweeps per forward pass in :meth:`CheckpointLabeller.label_sweeps`.
        device: ``cpu`` or ``cuda[:i]``.
        progress: True for a rich progress bar over sweeps, or a ``(done, total)`` callback.
        threads: torch CPU threads for this process (None: leave torch's setting); 1 avoids the
            stalls of CPU sparse convolutions on cores shared with other jobs.
        beyond_grid: ``void`` or ``clip`` for points beyond the network's radial range (module docstring).
    """
    if threads is not None:
        torch.set_num_threads(int(threads))
    if ckpt in (None, "", "???"):
        raise RossConfigError("the lidar model needs a checkpoint: give ckpt=FILE (a train_lidar.py .ckpt)")
    path = Path(str(ckpt)).expanduser()
    obj = read_checkpoint(path)
    meta = checkpoint_metadata(path, obj)
    net = instantiate(meta["net_config"])
    load_net_checkpoint(net, path, obj)
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise RossConfigError(f"lidar labeller device={device!r}, but no CUDA device is available")
    callback = bar_callback("lidar sweeps") if progress is True else (progress or None)
    return CheckpointLabeller(net, meta["rellis_ids"], intensity_scale=meta["intensity_scale"],
                              batch_size=batch_size, device=device, progress=callback, beyond_grid=beyond_grid)
