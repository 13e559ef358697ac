"""Proofs that the data pipeline is not what stops a model from learning.

* Alignment: a bright square fixed in the world lands on its label pixels in every ch3 channel
  and in the mask, through the real pose warp and every augmentation (rotation, left/right and
  forward/back flips), for many random draws; area from outside a grid is the ignore index in
  the mask and "no return" in the image.
* Overfit: a few-layer network fits ch3 samples read through the real ``RadarSegDataset`` (with
  augmentation and standardisation) to train mIoU >= 0.9. One class ("bushes") is visible only
  in the previous scans t-1, t-2: its label at scan t lies where the *warped* previous scans put
  it, so the bound is reachable only if the warp is right; the same training with the warp in the
  wrong direction stays far below it (negative control: the test can fail).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import torch
from h5_fixtures import WorldSquare, random_poses, render_squares, write_sequence
from torch import nn
from torch.utils.data import DataLoader

from ross.analysis.metrics import segmentation_metrics
from ross.datasets import transforms
from ross.datasets.radarseg import RadarSegDataset, power_histogram
from ross.datasets.transforms import BevAugment, histogram_stats
from ross.geometry import invert
from ross.sensors.navtech import grid_coordinates
from ross.taxonomy import BUSHES, GROUND, IGNORE_INDEX, OBSTACLES, build_remap
from ross.tasks.radar_segmentation import segmentation_loss

SIZE, RES = 64, 0.5
NAMES = ["ground", "bushes", "obstacles"]
REMAP = build_remap(NAMES, {"ground": GROUND, "bushes": BUSHES, "obstacles": OBSTACLES})
GRASS, BUSH, TREE = 3, 19, 4  # RELLIS-3D ids -> training ids 0, 1, 2
BACKGROUND, BRIGHT = 4000, 60000


@pytest.fixture()
def one_thread():
    """Run on one CPU thread (the timing budget is for one core); restore the setting after."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two boolean masks."""
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def embed(S: np.ndarray) -> np.ndarray:
    """4x4 of a 3x3 planar map (rotation/flip + translation) acting on (x, y)."""
    out = np.eye(4)
    out[:2, :2], out[:2, 3] = S[:2, :2], S[:2, 2]
    return out


def pixel_of(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Continuous (row, col) in a grid of the points that aug-grid pixel centres map to under ``T``."""
    gx, gy = grid_coordinates(SIZE, RES)
    x = T[0, 0] * gx + T[0, 1] * gy + T[0, 3]
    y = T[1, 0] * gx + T[1, 1] * gy + T[1, 3]
    c = (SIZE - 1) / 2
    return c - x / RES, c - y / RES


def outside(rows: np.ndarray, cols: np.ndarray, margin: float) -> np.ndarray:
    """True where a continuous pixel position lies more than ``margin`` px beyond the grid's edge."""
    lo, hi = -0.5 - margin, SIZE - 0.5 + margin
    return (rows < lo) | (rows > hi) | (cols < lo) | (cols > hi)


def centroid(w: np.ndarray) -> np.ndarray:
    """Weighted (row, col) centre."""
    rows, cols = np.indices(w.shape)
    return np.array([(w * rows).sum(), (w * cols).sum()]) / w.sum()


class RecordingAugment(BevAugment):
    """The real :class:`BevAugment` draw, remembered so the test knows where the scene must land."""

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        S = super().sample(rng)
        object.__setattr__(self, "last", S)
        return S


# ----------------------------------------------------------------------------- alignment


def square_sequence(tmp_path: Path, n: int = 6, seed: int = 3) -> tuple[Path, np.ndarray, WorldSquare]:
    """A radar moving and turning by random steps around one bright 6 m square fixed in the world."""
    rng = np.random.default_rng(seed)
    poses = random_poses(n, rng, step_m=(1.0, 2.0), yaw_rad=0.4)
    cx, cy = poses[:, :2, 3].mean(axis=0)
    sq = WorldSquare(cx + 1.5, cy - 1.0, 3.0, TREE, BRIGHT)
    radar, labels = render_squares(poses, [sq], size_px=SIZE, resolution_m=RES, background=BACKGROUND)
    path = write_sequence(tmp_path, "square", n=n, size_px=SIZE, resolution_m=RES, radar=radar, labels=labels,
                          valid=np.ones((n, SIZE, SIZE), bool), poses=poses)
    return path, poses, sq


AUGMENTS = {
    "none": None,
    "rotate": RecordingAugment(rotate_deg=180.0, flip_lr=0.0, flip_fb=0.0),
    "flip_lr": RecordingAugment(rotate_deg=0.0, flip_lr=1.0, flip_fb=0.0),
    "flip_fb": RecordingAugment(rotate_deg=0.0, flip_lr=0.0, flip_fb=1.0),
    "all": RecordingAugment(rotate_deg=180.0, flip_lr=0.5, flip_fb=0.5),
}


@pytest.mark.parametrize("aug", AUGMENTS)
def test_planted_square_lands_on_its_label_in_every_channel(tmp_path: Path, aug: str) -> None:
    # Catches: previous scans warped by T_cur_prev instead of T_prev_cur (ch1/ch2 squares off the
    # mask); augmentation applied to the image but not the mask, or with S for one and inv(S) for
    # the other; augmentation composed on the wrong side of the pose (S @ T_prev_cur); a flip
    # mirrored about the other axis in image vs mask; a half-pixel grid offset (centroid check);
    # the rotated-in border filled with ground (0) instead of 255, or the image border with a
    # value other than "no return".
    path, poses, sq = square_sequence(tmp_path)
    augment = AUGMENTS[aug]
    ds = RadarSegDataset([path], frames=3, remap=REMAP, normalization="linear", augment=augment)
    torch.manual_seed(7)
    ds._rng = None  # re-seed the dataset's generator from the seed just set
    thr = (BACKGROUND + BRIGHT) / 2 / 65535
    gx, gy = grid_coordinates(SIZE, RES)
    draws = 1 if augment is None else 10
    ignored = 0
    for _ in range(draws):
        for t in range(len(ds)):
            s = ds[t]
            S = np.eye(3) if augment is None else augment.last
            img, mask = s["image"].numpy(), s["mask"].numpy()
            # where the world square must be in the augmented grid (pixel centres, the label rule)
            T_world_aug = poses[t] @ embed(S)
            wx = T_world_aug[0, 0] * gx + T_world_aug[0, 1] * gy + T_world_aug[0, 3]
            wy = T_world_aug[1, 0] * gx + T_world_aug[1, 1] * gy + T_world_aug[1, 3]
            expected = (np.abs(wx - sq.x) <= sq.half_m) & (np.abs(wy - sq.y) <= sq.half_m)
            centre = (invert(T_world_aug) @ np.array([sq.x, sq.y, 0.0, 1.0]))[:2]
            centre_px = (SIZE - 1) / 2 - centre / RES  # continuous (row, col)
            # bounds: measured minima 0.877 / 0.94 / 0.868 and maxima 0.36 / 0.05 px over 20 draws;
            # the mask is nearest-resampled (jagged edges under rotation), the image bilinear
            obstacle = mask == 2
            assert iou(obstacle, expected) >= 0.85, (aug, t)
            assert np.abs(centroid(obstacle.astype(float)) - centre_px).max() < 0.5, (aug, t)
            for k in range(3):
                bright = img[k] > thr
                assert iou(bright, expected) >= 0.9, (aug, t, k)
                assert iou(bright, obstacle) >= 0.8, (aug, t, k)
                excess = np.clip(img[k] - BACKGROUND / 65535, 0, None) * (img[k] > 0)
                assert np.abs(centroid(excess) - centre_px).max() < 0.15, (aug, t, k)  # sub-pixel
                # area from outside the source scan's grid is "no return" (channel source: replicate rule)
                src = max(t - k, 0)
                rows, cols = pixel_of(invert(poses[src]) @ T_world_aug)
                far = outside(rows, cols, 1.0)
                assert np.all(img[k][far] == ds.fill), (aug, t, k)
                assert np.all(img[k][~outside(rows, cols, -1.0)] > 0), (aug, t, k)  # inside: background
            rows, cols = pixel_of(embed(S))
            assert np.all(mask[outside(rows, cols, 1.0)] == IGNORE_INDEX), (aug, t)
            assert not np.any(mask[~outside(rows, cols, -1.0)] == IGNORE_INDEX), (aug, t)  # all valid inside
            ignored += int((mask == IGNORE_INDEX).any())
    if aug in ("rotate", "all"):
        assert ignored > draws * len(ds) // 2  # most rotations bring in outside area: the check above bit


# ----------------------------------------------------------------------------- overfit


def place_squares(rng: np.random.Generator, pose: np.ndarray, kinds: list[tuple[int, tuple[int, ...]]],
                  half_m: float = 2.0) -> list[WorldSquare]:
    """Squares 3..9 m from ``pose`` (in its frame), 1 m apart at least in any direction (rejection)."""
    out: list[WorldSquare] = []
    centres: list[np.ndarray] = []
    for label, hidden in kinds:
        for _ in range(1000):
            r, a = rng.uniform(3.0, 9.0), rng.uniform(-np.pi, np.pi)
            p = (pose @ np.array([r * np.cos(a), r * np.sin(a), 0.0, 1.0]))[:2]
            if all(np.abs(p - q).max() > 2 * half_m + 1.0 for q in centres):
                break
        else:
            raise RuntimeError("cannot place the squares apart; use fewer or smaller ones")
        centres.append(p)
        out.append(WorldSquare(float(p[0]), float(p[1]), half_m, label, BRIGHT, hidden))
    return out


def probe_files(root: Path, n_files: int = 4, seed: int = 0) -> list[Path]:
    """``n_files`` sequences of 3 scans: two obstacles seen in every scan and two bushes seen only
    in scans 0 and 1; noisy background; the radar moves 2-3 m and turns up to 0.3 rad per scan."""
    rng = np.random.default_rng(seed)
    files = []
    for i in range(n_files):
        poses = random_poses(3, rng, step_m=(2.0, 3.0), yaw_rad=0.3)
        squares = place_squares(rng, poses[2], [(TREE, ()), (TREE, ()), (BUSH, (2,)), (BUSH, (2,))])
        noise = rng.integers(2000, 8000, size=(3, SIZE, SIZE))
        radar, labels = render_squares(poses, squares, size_px=SIZE, resolution_m=RES, background=noise)
        files.append(write_sequence(root, f"probe{i}", n=3, size_px=SIZE, resolution_m=RES, radar=radar,
                                    labels=labels, valid=np.ones((3, SIZE, SIZE), bool), poses=poses))
    return files


def probe_dataset(files: list[Path], augment: BevAugment | None) -> RadarSegDataset:
    """ch3, standardised (statistics of the files, as the data module does), one sample per file (t = 2)."""
    stats = dict(zip(("mean", "std"), histogram_stats(power_histogram(files), "log")))
    return RadarSegDataset(files, frames=3, remap=REMAP, normalization={"kind": "standardize", "base": "log"},
                           stats=stats, augment=augment, first_frames="skip")


def tiny_net(in_channels: int = 3, classes: int = 3, width: int = 16) -> nn.Module:
    """Three conv layers (receptive field 5x5): enough to threshold and combine channels per pixel."""
    return nn.Sequential(
        nn.Conv2d(in_channels, width, 3, padding=1), nn.ReLU(),
        nn.Conv2d(width, width, 3, padding=1), nn.ReLU(),
        nn.Conv2d(width, classes, 1),
    )


def train(ds: RadarSegDataset, steps: int = 150, seed: int = 0) -> nn.Module:
    """Adam on the project's loss (``segmentation_loss``, 255 ignored), batches of every sample."""
    torch.manual_seed(seed)
    ds._rng = None
    net = tiny_net()
    opt = torch.optim.Adam(net.parameters(), lr=1e-2)
    loader = DataLoader(ds, batch_size=len(ds), shuffle=True, num_workers=0)
    step = 0
    while step < steps:
        for batch in loader:
            loss = segmentation_loss(net(batch["image"]), batch["mask"])
            opt.zero_grad()
            loss.backward()
            opt.step()
            step += 1
    return net


@torch.no_grad()
def confusion(net: nn.Module, ds: RadarSegDataset, k: int = 3) -> np.ndarray:
    """Dataset-level ``M[true, pred]`` over pixels whose label is not 255."""
    M = np.zeros((k, k), dtype=np.int64)
    for batch in DataLoader(ds, batch_size=len(ds), num_workers=0):
        pred = net(batch["image"]).argmax(1).numpy().ravel()
        true = batch["mask"].numpy().ravel()
        keep = true != IGNORE_INDEX
        M += np.bincount(true[keep] * k + pred[keep], minlength=k * k).reshape(k, k)
    return M


@pytest.fixture(scope="module")
def probe(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    return probe_files(tmp_path_factory.mktemp("probe"))


def test_tiny_net_overfits_ch3_samples_through_warp_and_augmentation(probe, one_thread) -> None:
    # Catches any defect that stops learning on data that is learnable: image and mask not
    # aligned through the warp or augmentation, labels remapped wrongly, normalisation that
    # erases contrast, a loss that ignores the wrong pixels. "bushes" are dark in scan t and bright
    # only in t-1, t-2: their IoU needs the previous scans warped onto the current label.
    start = time.perf_counter()
    net = train(probe_dataset(probe, BevAugment(rotate_deg=180.0, flip_lr=0.5, flip_fb=0.5)))
    m = segmentation_metrics(confusion(net, probe_dataset(probe, None)))
    print(f"train IoU {dict(zip(NAMES, np.round(m['iou'], 3).tolist()))} mIoU {m['miou']:.3f} "
          f"in {time.perf_counter() - start:.1f} s")
    assert m["miou"] >= 0.9, m  # measured 0.96-0.98 over 4 data and 2 training seeds
    assert m["iou"].min() >= 0.85, m


WRONG_WARPS = {
    # T_cur_prev used as T_prev_cur: the previous scans move the wrong way
    "inverse": ("invert", lambda T: T if T.shape[-1] == 3 else invert(T)),
    # channels stacked as recorded, not warped into scan t's grid
    "none": ("planar", lambda T: np.eye(3)),
}


@pytest.mark.parametrize("wrong", WRONG_WARPS)
def test_overfit_fails_when_the_previous_scans_are_warped_wrongly(probe, one_thread, monkeypatch, wrong) -> None:
    # Negative control, so the test above can fail: the same recipe with a wrong pose warp puts the
    # bushes of t-1, t-2 metres away from their label; they cannot be learnt (measured IoU 0.0),
    # while obstacles (seen in scan t) still are (0.92-0.94).
    monkeypatch.setattr(transforms, *WRONG_WARPS[wrong])  # in channel_warps, the one pose composition
    net = train(probe_dataset(probe, BevAugment(rotate_deg=180.0, flip_lr=0.5, flip_fb=0.5)))
    m = segmentation_metrics(confusion(net, probe_dataset(probe, None)))
    print(f"warp {wrong}: train IoU {dict(zip(NAMES, np.round(m['iou'], 3).tolist()))} mIoU {m['miou']:.3f}")
    assert m["iou"][1] < 0.5 and m["miou"] < 0.8, m
    assert m["iou"][2] >= 0.8, m  # the recipe itself still learns what scan t shows
