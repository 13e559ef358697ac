"""``transform_on=device``: raw samples and the batched DeviceTransform equal the CPU path.

The same sample index and augmentation seed through both paths give images equal within
:func:`~ross.datasets.device_transform.bilinear_tolerance` of the normalisation table's range
(float32 coordinate rounding of two bilinear resamplers) and masks equal except at no more than
:data:`~ross.datasets.device_transform.NEAREST_TOLERANCE` of the pixels, each on a class boundary
(nearest-neighbour rounding of a coordinate at a half-integer); identity warps are bit-equal.
"""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from h5_fixtures import random_poses, write_dataset, write_sequence
from torch.utils.data import DataLoader, default_collate

from ross.datasets.datamodule import RadarSegDataModule
from ross.datasets.device_transform import (
    NEAREST_TOLERANCE,
    DeviceTransform,
    bilinear_tolerance,
    grid_theta,
    identity_warps,
    is_raw_batch,
    sampling_grid,
)
from ross.datasets.radarseg import RadarSegDataset
from ross.datasets.resumable import EpochSampler
from ross.datasets.transforms import BevAugment
from ross.errors import RossConfigError
from ross.taxonomy import BUSHES, GROUND, OBSTACLES, build_remap

SIZE = 96
RES = 0.5
REMAP = build_remap(["ground", "bushes", "obstacles"], {"ground": GROUND, "bushes": BUSHES, "obstacles": OBSTACLES})
AUGMENT = BevAugment(rotate_deg=180.0, flip_lr=0.5, flip_fb=0.5)
NORMS = [{"kind": "log"}, {"kind": "standardize", "base": "linear", "mean": 0.3, "std": 0.2}]


def moving_sequence(tmp_path: Path, n: int = 5, **kw) -> Path:
    """A sequence whose radar moves and turns by random steps (generic, non-integer pose warps)."""
    return write_sequence(tmp_path, "s", n=n, size_px=SIZE, resolution_m=RES,
                          poses=random_poses(n, np.random.default_rng(3), step_m=(0.3, 2.0)), seed=5, **kw)


def pair(path: Path, **kw) -> tuple[RadarSegDataset, RadarSegDataset]:
    """The same dataset in the CPU and the device mode."""
    kw.setdefault("normalization", {"kind": "log"})
    kw.setdefault("augment", AUGMENT)
    return (RadarSegDataset([path], remap=REMAP, mask_dtype=torch.uint8, **kw),
            RadarSegDataset([path], remap=REMAP, mask_dtype=torch.uint8, transform_on="device", **kw))


def both_batches(cpu: RadarSegDataset, dev: RadarSegDataset, items: list) -> tuple[dict, dict]:
    """One batch of ``items`` through the CPU path, and through raw samples + DeviceTransform."""
    return default_collate([cpu[i] for i in items]), dev.device_transform()(default_collate([dev[i] for i in items]))


def boundary_only(cpu_mask: torch.Tensor, dev_mask: torch.Tensor) -> bool:
    """True if every pixel where the masks differ holds, on the device, a label of the CPU mask's 3x3
    neighbourhood there (a nearest-neighbour pick of the adjacent source pixel)."""
    diff = cpu_mask != dev_mask
    if not diff.any():
        return True
    padded = F.pad(cpu_mask.float().unsqueeze(1), (1, 1, 1, 1), value=-1.0)  # (B, 1, H+2, W+2)
    near = F.unfold(padded, 3).view(cpu_mask.shape[0], 9, *cpu_mask.shape[1:])  # (B, 9, H, W)
    found = (near == dev_mask.float().unsqueeze(1)).any(1)
    return bool(found[diff].all())


def assert_equivalent(cpu_batch: dict, dev_batch: dict, lut: np.ndarray) -> None:
    """The device path's batch equals the CPU path's within the stated tolerances."""
    assert dev_batch.keys() == cpu_batch.keys() and not is_raw_batch(dev_batch)
    a, b = cpu_batch["image"], dev_batch["image"]
    assert b.dtype == torch.float32 and b.shape == a.shape
    span = float(lut.max() - lut.min())
    assert (a - b).abs().max().item() <= bilinear_tolerance(a.shape[-1]) * span
    ma, mb = cpu_batch["mask"], dev_batch["mask"]
    assert mb.dtype == ma.dtype and mb.shape == ma.shape
    assert (ma != mb).float().mean().item() <= NEAREST_TOLERANCE
    assert boundary_only(ma, mb)
    assert torch.equal(cpu_batch["index"], dev_batch["index"]) and cpu_batch["sequence"] == dev_batch["sequence"]


# ----------------------------------------------------------------------------- equality with the CPU path


@pytest.mark.parametrize("frames", [1, 3])
@pytest.mark.parametrize("first_frames", ["replicate", "zeros", "skip"])
@pytest.mark.parametrize("norm", NORMS, ids=["log", "standardize"])
def test_device_path_equals_cpu_path(tmp_path: Path, frames: int, first_frames: str, norm: dict) -> None:
    path = moving_sequence(tmp_path)
    cpu, dev = pair(path, frames=frames, first_frames=first_frames, normalization=norm)
    items = [(i, (7, 0, i)) for i in range(len(cpu))] + [(0, (7, 1, 0)), (len(cpu) - 1, (7, 2, 0))]
    cpu_batch, dev_batch = both_batches(cpu, dev, items)
    assert_equivalent(cpu_batch, dev_batch, cpu.lut)
    if first_frames == "zeros" and frames == 3:  # scan 0's missing channels: exactly "no return"
        assert torch.all(dev_batch["image"][0, 1:] == cpu.fill)


@pytest.mark.parametrize("frames", [1, 3])
def test_identity_warps_are_bit_equal(tmp_path: Path, frames: int) -> None:
    # No augmentation: ch1 and channel 0 of ch3 are not resampled, in either path.
    cpu, dev = pair(moving_sequence(tmp_path), frames=frames, augment=None)
    cpu_batch, dev_batch = both_batches(cpu, dev, list(range(len(cpu))))
    assert torch.equal(cpu_batch["image"][:, 0], dev_batch["image"][:, 0])
    assert torch.equal(cpu_batch["mask"], dev_batch["mask"])
    assert_equivalent(cpu_batch, dev_batch, cpu.lut)


def test_exact_quarter_turn_and_flips(tmp_path: Path) -> None:
    # Whole-pixel moves: both paths land on pixel centres (up to float32 rounding of the coordinates).
    from ross.geometry import se2

    poses = np.stack([se2(0.0, 0.0, 0.0), se2(1.0, 0.5, math.pi / 2), se2(2.0, -1.5, math.pi)])
    path = write_sequence(tmp_path, "s", n=3, size_px=SIZE, resolution_m=RES, poses=poses, seed=11)
    cpu, dev = pair(path, frames=3, augment=BevAugment(rotate_deg=0.0, flip_lr=0.5, flip_fb=0.5))
    cpu_batch, dev_batch = both_batches(cpu, dev, [(2, (s,)) for s in range(8)])
    assert torch.allclose(cpu_batch["image"], dev_batch["image"], atol=5e-5, rtol=0)
    assert torch.equal(cpu_batch["mask"], dev_batch["mask"])


def test_invalid_pixels_and_ignored_classes_are_255_in_both_paths(tmp_path: Path) -> None:
    labels = np.full((3, SIZE, SIZE), 3, dtype=np.uint8)  # grass -> ground
    labels[:, :, 40:60] = 19  # bush -> bushes
    labels[:, 70:80, :] = 7   # sky -> ignored
    valid = np.ones((3, SIZE, SIZE), dtype=bool)
    valid[:, :20, :30] = False
    path = moving_sequence(tmp_path, n=3, labels=labels, valid=valid)
    cpu, dev = pair(path, frames=3)
    raw = dev[2]["mask"].numpy()  # the hand-over: remapped, not warped
    assert (raw[:20, :30] == 255).all() and (raw[70:80] == 255).all() and (raw[20:70, 40:60] == 1).all()
    assert (raw[20:70, :40] == 0).all()
    cpu_batch, dev_batch = both_batches(cpu, dev, [(2, (s,)) for s in range(6)])
    assert_equivalent(cpu_batch, dev_batch, cpu.lut)
    for m in dev_batch["mask"]:  # rotated: the invalid corner, the ignored band and the outside are 255
        assert (m == 255).float().mean() > 0.1 and set(torch.unique(m).tolist()) <= {0, 1, 255}


# ----------------------------------------------------------------------------- the raw sample


def test_raw_sample_contract(tmp_path: Path) -> None:
    cpu, dev = pair(moving_sequence(tmp_path), frames=3)
    s = dev[(3, (1, 0, 3))]
    assert set(s) == {"raw", "mask", "warp", "sequence", "index"}
    assert s["raw"].dtype == torch.uint16 and s["raw"].shape == (3, SIZE, SIZE)
    assert s["mask"].dtype == torch.uint8 and s["mask"].shape == (SIZE, SIZE)
    assert s["warp"].dtype == torch.float32 and s["warp"].shape == (3, 2, 3)
    assert (s["sequence"], s["index"]) == ("s", 3)
    import h5py

    with h5py.File(cpu.infos[0].path) as f:
        assert np.array_equal(s["raw"].numpy(), f["radar"][1:4][::-1])  # channels [t, t-1, t-2], as stored
    nbytes = s["raw"].numel() * 2 + s["mask"].numel()
    c = cpu[(3, (1, 0, 3))]
    assert nbytes < 0.6 * (c["image"].numel() * 4 + c["mask"].numel())


def test_augmentation_is_reproducible_under_the_seed(tmp_path: Path) -> None:
    cpu, dev = pair(moving_sequence(tmp_path), frames=3)
    a, b, c = dev[(2, (0, 0, 2))], dev[(2, (0, 0, 2))], dev[(2, (0, 1, 2))]
    assert torch.equal(a["warp"], b["warp"]) and not torch.equal(a["warp"], c["warp"])
    # the same draw as the CPU path's (the warps are the composition both paths share)
    from ross.datasets.transforms import channel_warps

    S = cpu.augmentation((0, 0, 2))
    expected = channel_warps(cpu.poses[0], 2, cpu.source_scans(2), S, SIZE, RES)
    assert np.allclose(a["warp"].numpy(), expected, atol=1e-4)
    # an epoch through a worker process equals the same epoch in this one
    sampler = EpochSampler(len(dev), seed=3, batch_size=2)
    here = [dev.device_transform()(b) for b in DataLoader(dev, batch_size=2, sampler=sampler)]
    there = [dev.device_transform()(b) for b in DataLoader(dev, batch_size=2, sampler=sampler, num_workers=1)]
    assert all(torch.equal(x["image"], y["image"]) and torch.equal(x["mask"], y["mask"]) for x, y in zip(here, there))


def test_transform_on_is_checked(tmp_path: Path) -> None:
    with pytest.raises(RossConfigError, match="transform_on"):
        RadarSegDataset([moving_sequence(tmp_path)], frames=1, remap=REMAP, normalization="log", transform_on="gpu")


# ----------------------------------------------------------------------------- the batched pieces


def test_sampling_grid_equals_affine_grid() -> None:
    theta = torch.randn(5, 2, 3)
    expected = F.affine_grid(theta, (5, 1, 33, 33), align_corners=True)
    assert torch.allclose(sampling_grid(theta, 33), expected, atol=1e-5)


def test_grid_theta_of_pixel_warps() -> None:
    eye = torch.eye(2, 3)
    assert torch.allclose(grid_theta(eye, 64), eye)
    shift = torch.tensor([[1.0, 0.0, 3.0], [0.0, 1.0, -2.0]])  # source pixel = output + (3, -2)
    theta = grid_theta(shift, 64)
    assert torch.allclose(theta[:, 2], torch.tensor([3.0, -2.0]) * 2 / 63)
    assert identity_warps(torch.stack([eye, shift])).tolist() == [True, False]


def test_normalize_indexes_the_whole_uint16_range() -> None:
    lut = np.random.default_rng(0).random(65536, dtype=np.float32)
    power = np.array([0, 1, 32767, 32768, 40000, 65535], dtype=np.uint16)
    got = DeviceTransform(lut).normalize(torch.from_numpy(power))
    assert np.array_equal(got.numpy(), lut[power])


def test_device_transform_pickles_without_its_device_tables() -> None:
    t = DeviceTransform(np.linspace(0, 1, 65536, dtype=np.float32))
    t.lut_on(torch.device("cpu"))
    clone = pickle.loads(pickle.dumps(t))
    assert clone._on_device == {} and torch.equal(clone.lut, t.lut) and clone.fill == 0.0
    with pytest.raises(ValueError, match="65536"):
        DeviceTransform(np.zeros(10, dtype=np.float32))


# ----------------------------------------------------------------------------- the data module's hook

CLASSES = {"name": "cls3", "names": ["ground", "bushes", "obstacles"],
           "groups": {"ground": list(GROUND), "bushes": list(BUSHES), "obstacles": list(OBSTACLES)}}
CH3 = {"name": "ch3", "frames": 3, "normalization": {"kind": "standardize", "base": "log"}, "first_frames": "replicate"}


def test_data_module_finishes_raw_batches_after_transfer(tmp_path: Path) -> None:
    root = write_dataset(tmp_path / "h5", ["a", "b", "c"], splits={"train": ["a", "b"], "val": ["c"]}, n=4,
                         size_px=64)

    def dm(mode: str) -> RadarSegDataModule:
        return RadarSegDataModule(root=root, input=CH3, classes=CLASSES, batch_size=3, transform_on=mode,
                                  augment={"rotate_deg": 180, "flip_lr": 0.5, "flip_fb": 0.5})

    cpu, dev = dm("cpu"), dm("device")
    assert dm("auto").resolved_transform_on() == "cpu"  # no trainer: the CPU
    for split in ("train", "val"):
        for a, raw in zip(cpu.dataloader(split), dev.dataloader(split)):
            assert is_raw_batch(raw) and not is_raw_batch(a)
            assert cpu.on_after_batch_transfer(a, 0) is a  # a finished batch passes through
            assert_equivalent(a, dev.on_after_batch_transfer(raw, 0), cpu.datasets[split].lut)
    with pytest.raises(RossConfigError, match="transform_on"):
        dm("gpu")


def test_the_task_refuses_a_raw_batch_with_a_way_out(tmp_path: Path) -> None:
    from ross.tasks.radar_segmentation import RadarSegTask

    _, dev = pair(moving_sequence(tmp_path), frames=1)
    task = RadarSegTask(torch.nn.Conv2d(1, 3, 1), class_names=["ground", "bushes", "obstacles"])
    with pytest.raises(RossConfigError, match="datamodule=dm.*transform_on=cpu"):
        task.training_step(default_collate([dev[0], dev[1]]), 0)
