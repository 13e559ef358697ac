"""RadarSegDataset: ch1/ch3 samples, pose warping, first scans, remap, normalisation, augmentation,
lazy HDF5 handles, and the errors a bad file causes."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from h5_fixtures import straight_poses, write_sequence
from torch.utils.data import DataLoader, default_collate

from ross.datasets.radarseg import RadarSegDataset, class_pixel_counts, power_histogram
from ross.datasets.transforms import BevAugment, Normalization, histogram_stats, pixel_warp, planar, warp_label
from ross.errors import RossConfigError, RossDataError
from ross.geometry import se2
from ross.sensors.navtech import grid_coordinates, xy_to_pixel
from ross.taxonomy import BUSHES, GROUND, OBSTACLES, build_remap

SIZE = 64
RES = 0.5
REMAP = build_remap(["ground", "bushes", "obstacles"], {"ground": GROUND, "bushes": BUSHES, "obstacles": OBSTACLES})


class FixedAugment(BevAugment):
    """An augmentation that always applies the given ``S_cur_aug``."""

    def __init__(self, S: np.ndarray) -> None:
        super().__init__()
        object.__setattr__(self, "S", np.asarray(S, dtype=np.float64))

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        return self.S


def rot(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def make_ds(path: Path | list[Path], frames: int = 1, **kw) -> RadarSegDataset:
    files = path if isinstance(path, list) else [path]
    kw.setdefault("normalization", "linear")
    return RadarSegDataset(files, frames=frames, remap=REMAP, **kw)


def point_scans(n: int, targets_xy: list[tuple[float, float] | None]) -> np.ndarray:
    """``(n, S, S) uint16`` scans, each zero but one pixel of power 60000 at the given radar-frame point."""
    radar = np.zeros((n, SIZE, SIZE), dtype=np.uint16)
    for k, xy in enumerate(targets_xy):
        if xy is not None:
            r, c = xy_to_pixel(np.array(xy[0]), np.array(xy[1]), SIZE, RES)
            radar[k, r, c] = 60000
    return radar


def centroid(img: np.ndarray) -> tuple[float, float]:
    """Power-weighted (row, col) centre of a non-negative image."""
    w = np.clip(img, 0, None).astype(np.float64)
    rows, cols = np.indices(img.shape)
    return float((w * rows).sum() / w.sum()), float((w * cols).sum() / w.sum())


# ----------------------------------------------------------------------------- shapes


@pytest.mark.parametrize("frames", [1, 3, 5])
def test_sample_shapes_and_types(tmp_path: Path, frames: int) -> None:
    path = write_sequence(tmp_path, "seqA", n=5, size_px=SIZE)
    ds = make_ds(path, frames=frames)
    assert len(ds) == 5
    s = ds[4]
    assert s["image"].shape == (frames, SIZE, SIZE) and s["image"].dtype == torch.float32
    assert s["mask"].shape == (SIZE, SIZE) and s["mask"].dtype == torch.int64
    assert s["sequence"] == "seqA" and s["index"] == 4
    assert set(torch.unique(s["mask"]).tolist()) <= {0, 1, 2, 255}


def test_indexes_every_scan_of_every_file(tmp_path: Path) -> None:
    a = write_sequence(tmp_path, "a", n=3, seed=1)
    b = write_sequence(tmp_path, "b", n=4, seed=2)
    ds = make_ds([a, b], frames=3)
    assert len(ds) == 7
    assert [ds.locate(i) for i in (0, 2, 3, 6)] == [("a", 0), ("a", 2), ("b", 0), ("b", 3)]
    with pytest.raises(IndexError):
        ds[7]


# ----------------------------------------------------------------------------- ch3 pose warping


def test_ch3_warp_integer_translation_and_quarter_turn_is_exact(tmp_path: Path) -> None:
    # Scan t-1 sees a target at the centre of pixel (20, 40); the radar then moved 2 m forward and
    # 1 m left and turned 90 degrees left. In the current frame the target must be at
    # T_cur_prev @ p_prev, again a pixel centre (moves by whole pixels, quarter turn about the centre).
    pose_prev = se2(10.0, 5.0, 0.3)
    pose_cur = pose_prev @ se2(2.0, 1.0, math.pi / 2)
    poses = np.stack([pose_prev, pose_prev, pose_cur])
    x, y = grid_coordinates(SIZE, RES)
    p_prev = np.array([x[20, 40], y[20, 40], 0.0, 1.0])
    radar = point_scans(3, [None, tuple(p_prev[:2]), None])
    assert radar[1, 20, 40] > 0
    path = write_sequence(tmp_path, "s", n=3, size_px=SIZE, resolution_m=RES, radar=radar, poses=poses)
    image = make_ds(path, frames=3)[2]["image"].numpy()

    p_cur = np.linalg.inv(pose_cur) @ pose_prev @ p_prev
    r, c = xy_to_pixel(p_cur[0], p_cur[1], SIZE, RES)
    assert np.unravel_index(np.argmax(image[1]), image[1].shape) == (r, c)
    assert image[1, r, c] == pytest.approx(60000 / 65535, abs=1e-5)
    assert np.count_nonzero(image[1]) == 1  # exact resampling: nothing smeared
    assert np.count_nonzero(image[0]) == 0  # the current scan has no target


def test_ch3_warp_arbitrary_pose_moves_target_where_the_pose_says(tmp_path: Path) -> None:
    # Two targets, seen in scans t-2 and t-1 under a generic rotation + translation.
    poses = np.stack([se2(0.0, 0.0, 0.0), se2(1.3, 0.4, 0.21), se2(2.7, 1.1, 0.47)])
    targets = [(6.0, -3.0), (-5.0, 4.0), None]
    radar = point_scans(3, targets)
    # Place each target's "truth" at its stored pixel centre (the sensor measured that pixel).
    x, y = grid_coordinates(SIZE, RES)
    path = write_sequence(tmp_path, "s", n=3, size_px=SIZE, resolution_m=RES, radar=radar, poses=poses)
    image = make_ds(path, frames=3)[2]["image"].numpy()
    for k, src in ((1, 1), (2, 0)):
        r0, c0 = np.argwhere(radar[src])[0]
        p_src = np.array([x[r0, c0], y[r0, c0], 0.0, 1.0])
        p_cur = np.linalg.inv(poses[2]) @ poses[src] @ p_src
        c = (SIZE - 1) / 2
        expected = (c - p_cur[0] / RES, c - p_cur[1] / RES)  # continuous (row, col)
        got = centroid(image[k])
        assert got == pytest.approx(expected, abs=0.05), (k, got, expected)


def test_planar_part_ignores_roll_pitch_and_z() -> None:
    from ross.geometry import from_xyz_rpy

    T = from_xyz_rpy(1.0, -2.0, 0.7, 0.0, 0.0, 0.4)
    assert planar(T) == pytest.approx(se2(1.0, -2.0, 0.4)[[0, 1, 3]][:, [0, 1, 3]])


# ----------------------------------------------------------------------------- first scans


def test_first_frames_replicate_uses_earliest_scan_pose_warped(tmp_path: Path) -> None:
    poses = straight_poses(4, step_m=1.0, yaw_step_rad=0.0)
    path = write_sequence(tmp_path, "s", n=4, size_px=SIZE, resolution_m=RES, poses=poses, seed=3)
    ds = make_ds(path, frames=3, first_frames="replicate")
    assert len(ds) == 4
    assert ds.source_scans(0) == [0, 0, 0] and ds.source_scans(1) == [1, 0, 0]
    s0 = ds[0]["image"]
    assert torch.equal(s0[0], s0[1]) and torch.equal(s0[0], s0[2])  # identity warp at scan 0
    s1 = ds[1]["image"]
    assert torch.equal(s1[1], s1[2])  # both scan 0 under the same relative pose
    # scan 0 seen from scan 1 (1 m = 2 rows ahead): row i of channel 1 is row i - 2 of scan 0
    raw0 = h5py.File(path, "r")["radar"][0] / 65535.0
    assert s1[1][2:].numpy() == pytest.approx(raw0[:-2], abs=1e-6)
    assert torch.all(s1[1][:2] == 0)  # out of scan 0's grid: zero power


def test_first_frames_zeros_and_skip(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "s", n=4, size_px=SIZE, seed=4)
    zeros = make_ds(path, frames=3, first_frames="zeros", normalization="log")
    im = zeros[1]["image"]
    assert torch.all(im[2] == 0.0) and im[1].abs().sum() > 0  # log(1 + 0) = 0: "no return"
    skip = make_ds(path, frames=3, first_frames="skip")
    assert len(skip) == 2 and [skip[i]["index"] for i in range(2)] == [2, 3]
    with pytest.raises(RossConfigError, match="first_frames"):
        make_ds(path, frames=3, first_frames="wrap")


# ----------------------------------------------------------------------------- mask


def test_mask_is_remapped_and_invalid_pixels_are_ignored(tmp_path: Path) -> None:
    labels = np.zeros((1, SIZE, SIZE), dtype=np.uint8)
    labels[0, :, :16] = 3    # grass -> ground (0)
    labels[0, :, 16:32] = 19  # bush -> bushes (1)
    labels[0, :, 32:48] = 4   # tree -> obstacles (2)
    labels[0, :, 48:56] = 7   # sky -> ignored
    labels[0, :, 56:] = 6     # water -> ignored
    valid = np.ones_like(labels, dtype=bool)
    valid[0, :8] = False
    path = write_sequence(tmp_path, "s", n=1, labels=labels, valid=valid)
    mask = make_ds(path)[0]["mask"].numpy()
    assert (mask[:8] == 255).all()
    body = mask[8:]
    assert (body[:, :16] == 0).all() and (body[:, 16:32] == 1).all() and (body[:, 32:48] == 2).all()
    assert (body[:, 48:] == 255).all()


# ----------------------------------------------------------------------------- normalisation


def test_normalisations_linear_log_standardize(tmp_path: Path) -> None:
    radar = np.zeros((1, SIZE, SIZE), dtype=np.uint16)
    radar[0, 0, :4] = [0, 99, 10000, 65535]
    path = write_sequence(tmp_path, "s", n=1, radar=radar)
    lin = make_ds(path, normalization="linear")[0]["image"][0, 0, :4].numpy()
    assert lin == pytest.approx([0.0, 99 / 65535, 10000 / 65535, 1.0], abs=1e-7)
    log = make_ds(path, normalization={"kind": "log"})[0]["image"][0, 0, :4].numpy()
    assert log == pytest.approx(np.log10(1 + np.array([0, 99, 10000, 65535.0])) / np.log10(65536), abs=1e-6)
    std = make_ds(path, normalization={"kind": "standardize", "base": "log"}, stats={"mean": 0.5, "std": 0.25})
    assert std[0]["image"][0, 0, :4].numpy() == pytest.approx((log - 0.5) / 0.25, abs=1e-5)
    with pytest.raises(RossConfigError, match="mean and std"):
        make_ds(path, normalization={"kind": "standardize"})
    with pytest.raises(RossConfigError, match="kind"):
        make_ds(path, normalization={"kind": "sqrt"})


def test_histogram_stats_equal_direct_mean_std(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "s", n=3, seed=5)
    raw = h5py.File(path, "r")["radar"][...].astype(np.float64)
    for base, values in (("linear", raw / 65535), ("log", np.log10(1 + raw) / np.log10(65536))):
        mean, std = histogram_stats(power_histogram([path], max_scans=None), base)
        assert mean == pytest.approx(values.mean(), rel=1e-9) and std == pytest.approx(values.std(), rel=1e-9)
    # A bounded sample reads evenly spaced scans only: scans 0 and 2 of 3.
    h2 = power_histogram([path], max_scans=2)
    assert h2.sum() == 2 * SIZE * SIZE
    assert np.array_equal(h2, np.bincount(raw[[0, 2]].astype(np.int64).ravel(), minlength=65536))


def test_class_pixel_counts_match_brute_force(tmp_path: Path) -> None:
    a = write_sequence(tmp_path, "a", n=3, seed=6)
    b = write_sequence(tmp_path, "b", n=2, seed=7)
    expected = np.zeros(3, dtype=np.int64)
    for p in (a, b):
        with h5py.File(p, "r") as f:
            ids = REMAP[f["label"][...]][f["valid"][...]]
        for k in range(3):
            expected[k] += np.count_nonzero(ids == k)
    assert np.array_equal(class_pixel_counts([a, b], REMAP, 3), expected)


def test_count_uint8_matches_bincount_in_both_paths() -> None:
    from ross.datasets.radarseg import count_uint8

    rng = np.random.default_rng(12)
    for shape in ((3, 17, 64), (2**12, 2**12)):  # calcHist path, and the exact path at 2**24 values
        a = rng.integers(0, 256, shape, dtype=np.uint8)
        assert np.array_equal(count_uint8(a), np.bincount(a.ravel(), minlength=256))
    assert count_uint8(np.zeros((0, 4), np.uint8)).sum() == 0


# ----------------------------------------------------------------------------- augmentation


def blob_sequence(tmp_path: Path, n: int = 3) -> Path:
    """Identical scans with a bush blob (high power) off-centre, ground elsewhere, no motion."""
    rr, cc = np.indices((SIZE, SIZE))
    blob = (rr - 14) ** 2 + (cc - 40) ** 2 <= 16
    radar = np.full((n, SIZE, SIZE), 5000, dtype=np.uint16)
    radar[:, blob] = 60000
    labels = np.full((n, SIZE, SIZE), 3, dtype=np.uint8)
    labels[:, blob] = 19
    poses = np.repeat(np.eye(4)[None], n, axis=0)
    return write_sequence(tmp_path, "blob", n=n, radar=radar, labels=labels,
                          valid=np.ones((n, SIZE, SIZE), dtype=bool), poses=poses)


def test_flips_are_exact_mirrors_of_image_and_label(tmp_path: Path) -> None:
    path = blob_sequence(tmp_path)
    plain = make_ds(path, frames=3)[2]
    lr = make_ds(path, frames=3, augment=FixedAugment(np.diag([1.0, -1.0, 1.0])))[2]  # y -> -y
    fb = make_ds(path, frames=3, augment=FixedAugment(np.diag([-1.0, 1.0, 1.0])))[2]  # x -> -x
    assert torch.equal(lr["image"], torch.flip(plain["image"], dims=[2]))
    assert torch.equal(lr["mask"], torch.flip(plain["mask"], dims=[1]))
    assert torch.equal(fb["image"], torch.flip(plain["image"], dims=[1]))
    assert torch.equal(fb["mask"], torch.flip(plain["mask"], dims=[0]))


def test_quarter_turn_rotates_about_the_radar_centre(tmp_path: Path) -> None:
    path = blob_sequence(tmp_path)
    plain = make_ds(path)[0]
    # S_cur_aug = R(+90°): the augmented frame is the scan's frame turned 90° left, so the
    # scene appears turned 90° right: a point at (x, y) shows at (-y, x)... in pixels rot90 clockwise.
    turned = make_ds(path, augment=FixedAugment(rot(math.pi / 2)))[0]
    assert torch.equal(turned["mask"], torch.rot90(plain["mask"], k=-1, dims=(0, 1)))
    assert torch.equal(turned["image"], torch.rot90(plain["image"], k=-1, dims=(1, 2)))


def test_random_augmentation_keeps_image_and_label_aligned_and_channels_identical(tmp_path: Path) -> None:
    path = blob_sequence(tmp_path)
    ds = make_ds(path, frames=3, augment=BevAugment(rotate_deg=180.0, flip_lr=0.5, flip_fb=0.5))
    torch.manual_seed(0)
    ds._rng = None
    for _ in range(6):
        s = ds[2]
        img, mask = s["image"].numpy(), s["mask"].numpy()
        # still poses: every channel is the same scan under the same single warp
        assert np.array_equal(img[0], img[1]) and np.array_equal(img[0], img[2])
        bush = mask == 1
        assert bush.sum() > 30
        # the labelled blob sits on the bright blob (bilinear edges aside)
        assert np.mean(img[0][bush] > 0.5) > 0.9
        inside = (mask == 0)
        assert np.mean(img[0][inside] < 0.5) > 0.97


def test_augmentation_composes_with_the_pose_warp(tmp_path: Path) -> None:
    # Moving radar (whole-pixel steps, quarter turns: exact resampling). The augmented ch3 sample
    # must equal the same augmentation applied to the un-augmented ch3 sample, for every channel.
    poses = np.stack([se2(0.0, 0.0, 0.0), se2(1.0, 0.5, math.pi / 2), se2(2.0, -1.5, math.pi)])
    path = write_sequence(tmp_path, "s", n=3, poses=poses, seed=11)
    plain = make_ds(path, frames=3)[2]
    # I_aug(q) = I(S q) with S = R F: the image turned (rot90 clockwise), then mirrored left/right.
    S = rot(math.pi / 2) @ np.diag([1.0, -1.0, 1.0])
    aug = make_ds(path, frames=3, augment=FixedAugment(S))[2]
    expected = torch.flip(torch.rot90(plain["image"], k=-1, dims=(1, 2)), dims=[2])
    assert torch.allclose(aug["image"], expected, atol=1e-6, rtol=0)  # float rounding of the composed warp
    assert torch.equal(aug["mask"], torch.flip(torch.rot90(plain["mask"], k=-1, dims=(0, 1)), dims=[1]))


def test_rotation_brings_in_ignored_area(tmp_path: Path) -> None:
    path = blob_sequence(tmp_path, n=1)
    s = make_ds(path, augment=FixedAugment(rot(math.pi / 4)))[0]
    mask, img = s["mask"].numpy(), s["image"].numpy()[0]
    for r, c in ((0, 0), (0, SIZE - 1), (SIZE - 1, 0), (SIZE - 1, SIZE - 1)):
        assert mask[r, c] == 255 and img[r, c] == 0.0
    assert mask[SIZE // 2, SIZE // 2] == 0  # centre stays labelled


def test_augmentation_repeats_with_the_same_seed(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "s", n=4, seed=8)
    ds = make_ds(path, frames=3, augment=BevAugment())

    def batches(seed: int) -> list[torch.Tensor]:
        loader = DataLoader(ds, batch_size=2, shuffle=True, num_workers=1,
                            generator=torch.Generator().manual_seed(seed))
        return [b["image"] for b in loader]

    a, b, c = batches(1), batches(1), batches(2)
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert not all(torch.equal(x, y) for x, y in zip(a, c))


def test_augment_config_validation() -> None:
    assert BevAugment.from_config(None) is None
    assert BevAugment.from_config({"enabled": False, "rotate_deg": 10}) is None
    assert BevAugment.from_config({"rotate_deg": 10}) == BevAugment(rotate_deg=10.0)
    with pytest.raises(RossConfigError, match="flip_lr"):
        BevAugment.from_config({"flip_lr": 2})
    with pytest.raises(RossConfigError, match="unknown keys"):
        BevAugment.from_config({"scale": 1.2})


def test_pixel_warp_identity() -> None:
    assert pixel_warp(np.eye(3), SIZE, RES) == pytest.approx(np.eye(3)[:2])


# ----------------------------------------------------------------------------- lazy HDF5 handles


def test_dataset_pickles_before_access_and_works_in_two_workers(tmp_path: Path) -> None:
    a = write_sequence(tmp_path, "a", n=3, seed=9)
    b = write_sequence(tmp_path, "b", n=3, seed=10)
    ds = make_ds([a, b], frames=3, normalization="log")
    assert ds._handles == {}  # nothing opened by the constructor
    clone = pickle.loads(pickle.dumps(ds))
    expected = torch.stack([ds[i]["image"] for i in range(len(ds))])
    assert len(ds._handles) == 2
    pickle.dumps(ds)  # open handles are dropped, not pickled
    loader = DataLoader(clone, batch_size=2, num_workers=2)
    got = torch.cat([batch["image"] for batch in loader])
    assert torch.equal(got, expected)
    assert clone._handles == {}  # the workers opened their own


# ----------------------------------------------------------------------------- errors


def test_missing_file_is_a_data_error(tmp_path: Path) -> None:
    with pytest.raises(RossDataError, match="nope.h5.*not found"):
        make_ds(tmp_path / "nope.h5")


def _rewrite(path: Path, name: str, data: np.ndarray | None) -> None:
    with h5py.File(path, "a") as f:
        del f[name]
        if data is not None:
            f.create_dataset(name, data=data)


def test_missing_dataset_is_a_data_error(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "s", n=2)
    _rewrite(path, "valid", None)
    with pytest.raises(RossDataError, match=r"s\.h5.*missing dataset /valid"):
        make_ds(path)


def test_shape_and_dtype_disagreements_are_data_errors(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "shape", n=2)
    _rewrite(path, "label", np.zeros((2, SIZE, SIZE - 1), dtype=np.uint8))
    with pytest.raises(RossDataError, match=r"shape\.h5.*/label.*shape"):
        make_ds(path)
    path = write_sequence(tmp_path, "count", n=2)
    _rewrite(path, "valid", np.ones((3, SIZE, SIZE), dtype=bool))
    with pytest.raises(RossDataError, match=r"count\.h5.*/valid has 3 scans"):
        make_ds(path)
    path = write_sequence(tmp_path, "dtype", n=2)
    _rewrite(path, "radar", np.zeros((2, SIZE, SIZE), dtype=np.float32))
    with pytest.raises(RossDataError, match=r"dtype\.h5.*/radar has dtype float32"):
        make_ds(path)


def test_non_rellis_label_id_is_a_data_error(tmp_path: Path) -> None:
    labels = np.full((3, SIZE, SIZE), 3, dtype=np.uint8)
    labels[2, 5, 5] = 2  # RELLIS-3D has no id 2
    labels[1, 0, 0] = 200
    path = write_sequence(tmp_path, "badids", n=3, labels=labels)
    with pytest.raises(RossDataError, match=r"badids\.h5: /label.*\[2, 200\]"):
        make_ds(path)


def test_files_on_different_grids_are_a_data_error(tmp_path: Path) -> None:
    a = write_sequence(tmp_path, "a", n=1, size_px=32)
    b = write_sequence(tmp_path, "b", n=1, size_px=SIZE)
    with pytest.raises(RossDataError, match="b.h5: grid 64 px"):
        make_ds([a, b])


def test_non_finite_pose_is_a_data_error(tmp_path: Path) -> None:
    poses = straight_poses(3)
    poses[1, 0, 3] = np.nan
    path = write_sequence(tmp_path, "nanpose", n=3, poses=poses)
    with pytest.raises(RossDataError, match=r"nanpose\.h5: /pose.*\[1\]"):
        make_ds(path)


def test_normalization_unknown_key_is_a_config_error() -> None:
    with pytest.raises(RossConfigError, match="unknown keys"):
        Normalization.from_config({"kind": "log", "gain": 2})


def test_uint8_mask_option_holds_the_same_ids(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "s", n=2, seed=13)
    wide, narrow = make_ds(path)[1]["mask"], make_ds(path, mask_dtype=torch.uint8)[1]["mask"]
    assert narrow.dtype == torch.uint8 and torch.equal(narrow.long(), wide)
    with pytest.raises(RossConfigError, match="mask_dtype"):
        make_ds(path, mask_dtype=torch.float32)


# ----------------------------------------------------------------------------- mask targets: /age, /truth

MAX_AGE_S = 2.0
#: ages (s) of the 8 column bands of a scan: the limit itself is kept, the next float16 above it is not
AGE_BANDS = (0.0, 1.0, MAX_AGE_S, 2.001953125, 7.5, np.nan, 0.5, MAX_AGE_S)


def step_masks(ds: RadarSegDataset, items: list[int]) -> np.ndarray:
    """``(B, H, W)`` masks of samples ``items`` as the training step sees them, through ``ds``'s transform path."""
    batch = default_collate([ds[i] for i in items])
    if ds.transform_on == "device":
        batch = ds.device_transform()(batch)
    return batch["mask"].numpy()


def aged_sequence(tmp_path: Path, n: int = 2) -> tuple[Path, np.ndarray]:
    """A sequence with ``/age`` in column bands (:data:`AGE_BANDS`, mirrored in odd scans), NaN on its
    invalid top rows; returns it and the mask ``max_age_s=MAX_AGE_S`` must give."""
    labels = np.full((n, SIZE, SIZE), 3, dtype=np.uint8)  # grass -> ground
    labels[:, :, SIZE // 2 :] = 19  # bush -> bushes
    valid = np.ones((n, SIZE, SIZE), dtype=bool)
    valid[:, :4] = False
    age = np.repeat(np.asarray(AGE_BANDS), SIZE // len(AGE_BANDS))[None, None, :].repeat(SIZE, 1).repeat(n, 0)
    age[1::2] = age[1::2, :, ::-1]
    age[~valid] = np.nan
    path = write_sequence(tmp_path, "aged", n=n, labels=labels, valid=valid, age=age)
    fresh = valid & (age <= MAX_AGE_S)  # NaN compares False: unknown ages are not fresh
    return path, np.where(fresh, REMAP[labels], 255).astype(np.uint8)


@pytest.mark.parametrize("transform_on", ["cpu", "device"])
def test_max_age_ignores_exactly_the_labels_older_than_it_and_the_nan_ones(tmp_path: Path, transform_on: str) -> None:
    path, expected = aged_sequence(tmp_path)
    aged = make_ds(path, max_age_s=MAX_AGE_S, transform_on=transform_on, mask_dtype=torch.uint8)
    got = step_masks(aged, [0, 1])
    np.testing.assert_array_equal(got, expected)
    assert (got[:, 4:] == 255).any(axis=(1, 2)).all() and (got[:, 4:] != 255).any(axis=(1, 2)).all()
    plain = step_masks(make_ds(path, transform_on=transform_on, mask_dtype=torch.uint8), [0, 1])
    assert (plain[:, 4:] != 255).all()  # without the limit every valid pixel keeps its label


def test_max_age_masks_the_same_pixels_on_both_transform_paths_under_augmentation(tmp_path: Path) -> None:
    path, expected = aged_sequence(tmp_path)
    quarter = FixedAugment(rot(math.pi / 2))  # whole-pixel turn: both paths' nearest picks agree exactly
    cpu = make_ds(path, max_age_s=MAX_AGE_S, augment=quarter, mask_dtype=torch.uint8)
    dev = make_ds(path, max_age_s=MAX_AGE_S, augment=quarter, mask_dtype=torch.uint8, transform_on="device")
    got_cpu, got_dev = step_masks(cpu, [0, 1]), step_masks(dev, [0, 1])
    np.testing.assert_array_equal(got_cpu, got_dev)
    M = pixel_warp(quarter.S, SIZE, RES)
    turned = np.stack([warp_label(m, M) for m in expected])
    assert not np.array_equal(turned, expected)
    np.testing.assert_array_equal(got_cpu, turned)  # the age-masked label, turned with the image


def test_max_age_needs_the_age_channel_and_a_number(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "noage", n=2)
    with pytest.raises(RossDataError, match=r"noage\.h5: no /age dataset.*max_age_s=2\.0.*regenerate its labels"):
        make_ds(path, max_age_s=MAX_AGE_S)
    for bad in (-1.0, "old", float("nan")):
        with pytest.raises(RossConfigError, match="data.max_age_s"):
            make_ds(path, max_age_s=bad)
    assert make_ds(path).max_age_s is None  # files without /age still train without the limit


@pytest.mark.parametrize("transform_on", ["cpu", "device"])
def test_target_truth_reads_the_truth_with_void_ignored(tmp_path: Path, transform_on: str) -> None:
    n = 2
    labels = np.full((n, SIZE, SIZE), 3, dtype=np.uint8)  # the generated labels: grass everywhere
    truth = np.full((n, SIZE, SIZE), 19, dtype=np.uint8)  # the truth: bush ...
    truth[:, :, :16] = 4   # ... tree -> obstacles
    truth[:, :, 16:24] = 0  # ... void: never a label, even where the classes map it
    truth[1, 40:] = 3  # scan 1 differs: grass at the bottom
    valid = np.zeros((n, SIZE, SIZE), dtype=bool)  # the labels cover nothing: /valid is not the truth's
    path = write_sequence(tmp_path, "twin", n=n, labels=labels, valid=valid, truth=truth)
    remap = build_remap(["ground", "bushes", "obstacles"],
                        {"ground": (*GROUND, "void"), "bushes": BUSHES, "obstacles": OBSTACLES})
    ds = RadarSegDataset([path], frames=1, remap=remap, normalization="linear", target="truth",
                         max_age_s=MAX_AGE_S, transform_on=transform_on, mask_dtype=torch.uint8)
    assert ds.max_age_s is None  # the truth has no age: the limit does not apply (nor need /age)
    got = step_masks(ds, [0, 1])
    np.testing.assert_array_equal(got, np.where(truth == 0, 255, remap[truth]))
    assert set(np.unique(got[1]).tolist()) == {0, 1, 2, 255}
    labelled = RadarSegDataset([path], frames=1, remap=remap, normalization="linear", mask_dtype=torch.uint8)
    assert (step_masks(labelled, [0]) == 255).all()  # target=label (the default) still reads /label + /valid


def test_target_truth_needs_the_truth(tmp_path: Path) -> None:
    path = write_sequence(tmp_path, "real", n=2)
    with pytest.raises(RossDataError, match=r"real\.h5: no /truth dataset.*target=truth"):
        make_ds(path, target="truth")
    with pytest.raises(RossConfigError, match="target='lidar'"):
        make_ds(path, target="lidar")
    truth = np.full((2, SIZE, SIZE), 3, dtype=np.uint8)
    truth[1, 3, 3] = 2  # RELLIS-3D has no id 2
    bad = write_sequence(tmp_path, "badtruth", n=2, truth=truth)
    with pytest.raises(RossDataError, match=r"badtruth\.h5: /truth.*\[2\]"):
        make_ds(bad, target="truth")
