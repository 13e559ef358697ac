"""``refine=learned``: a small CNN that corrects projected labels, trained on twin sequences with truth.

It reads, per pixel, the projected label (one-hot over RELLIS-3D's ids), whether it is valid and
the radar's log power, and gives a RELLIS id per valid pixel. Its logits start as the projected
label itself (a learnt multiple of the one-hot input is added to them), so an untrained or
unsure refiner leaves labels as they are. :func:`fit_refiner` trains it on sequence files that
hold ``/truth`` (the twin's), against the truth on valid pixels; ``ross labels refine=learned
refine.model=<name or .pt>`` applies it. What it assumes: the LIDAR-radar differences it learnt
on the twin (what the radar's beam reaches, how a voxel map's edges fall onto pixels) are those
of the recording it is applied to: the same grid resolution, a similar sensor pair and terrain.
Applied to real data it is a twin-trained prior, not a measurement.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ross.datasets.labelgen.refine import Refiner, ScanLabels, register_refiner
from ross.datasets.labelgen.voxel_keys import ID_TO_INDEX, INDEX_TO_ID
from ross.errors import RossDataError

NUM_LABELS = len(INDEX_TO_ID)
FORMAT = "ross-label-refiner"
#: refiners shipped with ROSS, by name (``refine.model=<name>``)
SHIPPED_DIR = Path(__file__).with_name("models")
_LOG_MAX = float(np.log1p(65535.0))


def _block(cin: int, cout: int, dilation: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=dilation, dilation=dilation, bias=False), nn.BatchNorm2d(cout), nn.ReLU(True),
        nn.Conv2d(cout, cout, 3, padding=dilation, dilation=dilation, bias=False), nn.BatchNorm2d(cout), nn.ReLU(True))


class RefinerNet(nn.Module):
    """Two-level U-Net over ``(NUM_LABELS + 2, H, W)`` features -> ``(NUM_LABELS, H, W)`` logits."""

    def __init__(self, width: int = 16) -> None:
        super().__init__()
        w = int(width)
        self.enc1 = _block(NUM_LABELS + 2, w)
        self.enc2 = _block(w, 2 * w)
        self.enc3 = _block(2 * w, 4 * w, dilation=2)
        self.dec2 = _block(6 * w, 2 * w)
        self.dec1 = _block(3 * w, w)
        self.head = nn.Conv2d(w, NUM_LABELS, 1)
        self.keep = nn.Parameter(torch.tensor(4.0))  # weight of the projected label in the logits

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        e1 = self.enc1(x)
        e2 = self.enc2(F.max_pool2d(e1, 2))
        e3 = self.enc3(F.max_pool2d(e2, 2))
        d2 = self.dec2(torch.cat([F.interpolate(e3, size=e2.shape[-2:], mode="bilinear", align_corners=False), e2], 1))
        d1 = self.dec1(torch.cat([F.interpolate(d2, size=e1.shape[-2:], mode="bilinear", align_corners=False), e1], 1))
        return self.head(d1) + self.keep * x[:, :NUM_LABELS]


def refiner_net(*, width: int = 16) -> RefinerNet:
    """The label refiner network (random weights)."""
    return RefinerNet(width=width)


def features(label: np.ndarray, valid: np.ndarray, radar: np.ndarray) -> torch.Tensor:
    """``(B, NUM_LABELS + 2, H, W)`` float32 refiner input of ``(B, H, W)`` labels, valid masks and powers."""
    idx = torch.from_numpy(ID_TO_INDEX[np.asarray(label, np.uint8)].astype(np.int64))
    idx = torch.where(idx == 255, torch.zeros_like(idx), idx)
    onehot = F.one_hot(idx, NUM_LABELS).permute(0, 3, 1, 2).float()
    v = torch.from_numpy(np.asarray(valid, bool)).float()[:, None]
    p = torch.from_numpy(np.log1p(np.asarray(radar, np.float32)) / _LOG_MAX)[:, None]
    return torch.cat([onehot * v, v, p], 1)


def predict(net: RefinerNet, label: np.ndarray, valid: np.ndarray, radar: np.ndarray) -> np.ndarray:
    """``(B, H, W) uint8`` refined RELLIS ids (the projected label where not valid)."""
    net.eval()
    with torch.inference_mode():
        idx = net(features(label, valid, radar)).argmax(1).numpy()
    return np.where(valid, INDEX_TO_ID[idx], label).astype(np.uint8)


def save_refiner(net: RefinerNet, path: str | Path, about: str = "") -> None:
    """Save ``net`` with its format tag and provenance (``about``)."""
    from ross.fileio import atomic_path

    with atomic_path(Path(path)) as tmp:
        torch.save({"format": FORMAT, "width": net.enc1[0].out_channels, "num_labels": NUM_LABELS,
                    "state_dict": net.state_dict(), "about": about}, tmp)


def load_refiner(spec: str | Path) -> RefinerNet:
    """A shipped refiner by name (:data:`SHIPPED_DIR`) or a ``.pt`` path from :func:`save_refiner`."""
    path = Path(spec)
    if "/" not in str(spec) and not str(spec).endswith(".pt"):
        path = SHIPPED_DIR / f"{spec}.pt"
        if not path.is_file():
            names = sorted(p.stem for p in SHIPPED_DIR.glob("*.pt"))
            raise RossDataError(f"refine.model={spec}: no shipped refiner of that name (have: {', '.join(names) or 'none'}); "
                                "or give a .pt path (ross.datasets.labelgen.refine.learned.fit_refiner)")
    if not path.is_file():
        raise RossDataError(f"{path}: refiner model not found")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise ValueError(f"format is not {FORMAT}")
        if int(doc["num_labels"]) != NUM_LABELS:
            raise ValueError(f"made for {doc['num_labels']} labels, this ROSS has {NUM_LABELS}")
        net = refiner_net(width=int(doc["width"]))
        net.load_state_dict(doc["state_dict"])
    except (OSError, RuntimeError, ValueError, KeyError, TypeError, pickle.UnpicklingError) as e:
        raise RossDataError(f"{path}: not a ross label refiner ({str(e).splitlines()[0][:160]})") from None
    return net.eval()


def _read_training_scans(files: Sequence[str | Path]) -> tuple[np.ndarray, ...]:
    labels, valids, radars, truths = [], [], [], []
    for p in files:
        with h5py.File(p, "r") as f:
            if "truth" not in f:
                raise RossDataError(f"{p}: no /truth dataset; a refiner is trained on twin sequences with truth")
            labels.append(f["label"][:])
            valids.append(f["valid"][:])
            radars.append(f["radar"][:])
            truths.append(f["truth"][:])
    return tuple(np.concatenate(a) for a in (labels, valids, radars, truths))


def _augment(arrays: Sequence[np.ndarray], rng: np.random.Generator, crop_px: int) -> list[np.ndarray]:
    """The same random ``crop_px`` square, quarter turn and flip of each ``(B, H, W)`` array."""
    h, w = arrays[0].shape[1:]
    c = min(int(crop_px), h, w)
    i, j = int(rng.integers(h - c + 1)), int(rng.integers(w - c + 1))
    k, flip = int(rng.integers(4)), bool(rng.integers(2))
    out = [np.rot90(a[:, i:i + c, j:j + c], k, axes=(1, 2)) for a in arrays]
    return [np.ascontiguousarray(a[:, :, ::-1] if flip else a) for a in out]


def fit_refiner(files: Sequence[str | Path], *, steps: int = 1500, batch_size: int = 8, crop_px: int = 64,
                lr: float = 2e-3, width: int = 16, seed: int = 0, log: Callable[[str], None] | None = None
                ) -> RefinerNet:
    """Train a refiner on sequence files with ``/truth``: cross-entropy against the true RELLIS id on
    valid pixels whose truth is not void (AdamW, cosine decay; random ``crop_px`` squares, quarter
    turns and flips)."""
    label, valid, radar, truth = _read_training_scans(files)
    target = ID_TO_INDEX[truth].astype(np.int64)
    target[(truth == 0) | ~valid | (target == 255)] = -100
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = refiner_net(width=width)
    opt = torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=steps)
    net.train()
    for step in range(steps):
        pick = rng.integers(0, len(label), batch_size)
        lab, val, rad, tgt = _augment([label[pick], valid[pick], radar[pick], target[pick]], rng, crop_px)
        loss = F.cross_entropy(net(features(lab, val, rad)), torch.from_numpy(tgt), ignore_index=-100)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if log is not None and (step % 100 == 0 or step == steps - 1):
            log(f"step {step}: loss {loss.item():.4f}")
    return net.eval()


class LearnedRefiner(Refiner):
    """Applies a :class:`RefinerNet` scan by scan."""

    def __init__(self, net: RefinerNet) -> None:
        self.net = net

    def refine(self, scan: ScanLabels) -> np.ndarray:
        return predict(self.net, scan.label[None], scan.valid[None], scan.radar[None])[0]


@register_refiner("learned")
def learned(cfg: Mapping[str, Any]) -> Refiner:
    """``refine=learned`` (conf/labels/refine/learned.yaml): ``model`` a shipped name or a .pt path."""
    torch.set_num_threads(max(1, int(cfg.get("threads", 1))))
    return LearnedRefiner(load_refiner(cfg.get("model", "twin_trail")))
