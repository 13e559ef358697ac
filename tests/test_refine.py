"""Label refinement (issue 16): each refiner fixes a planted error and leaves correct labels alone;
the age of a label (when the LIDAR saw it) through the voxel map and the projection."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import torch

from ross.datasets.labelgen.projection import ProjectionConfig, project_labels
from ross.datasets.labelgen.refine import ScanLabels, is_identity, make_refiner, refine_open_file
from ross.datasets.labelgen.refine.consistency import ConsistencyRefiner, cell_keys, world_cells
from ross.datasets.labelgen.refine import learned
from ross.datasets.labelgen.voxel_times import VoxelTimes, voxel_age_s
from ross.datasets.labelgen.vote import voxel_vote
from ross.errors import RossConfigError, RossDataError
from ross.geometry import from_xyz_rpy
from ross.sensors.navtech import grid_coordinates

GRASS, TREE, BUSH = 3, 4, 19
SIZE, RES = 32, 0.5


def _world_label(wx: np.ndarray, wy: np.ndarray) -> np.ndarray:
    """A hand-made world: grass, a tree disc at (4, 2) m, a bush square around (-3, -3) m."""
    out = np.full(wx.shape, GRASS, np.uint8)
    out[np.hypot(wx - 4.0, wy - 2.0) < 2.0] = TREE
    out[(np.abs(wx + 3.0) < 1.5) & (np.abs(wy + 3.0) < 1.5)] = BUSH
    return out


def _scans(n: int = 8) -> list[ScanLabels]:
    """Scans along x with a turn, each labelled from the world exactly; all valid."""
    gx, gy = grid_coordinates(SIZE, RES)
    out = []
    for k in range(n):
        pose = from_xyz_rpy(0.4 * k, 0.1 * k, 0.0, 0.0, 0.0, 0.07 * k)
        wx = pose[0, 0] * gx + pose[0, 1] * gy + pose[0, 3]
        wy = pose[1, 0] * gx + pose[1, 1] * gy + pose[1, 3]
        out.append(ScanLabels(_world_label(wx, wy), np.ones((SIZE, SIZE), bool),
                              np.zeros((SIZE, SIZE), np.uint16), pose, RES))
    return out


def _run(refiner, scans: list[ScanLabels]) -> list[np.ndarray]:
    if refiner.needs_sequence:
        for s in scans:
            refiner.observe(s)
    return [refiner.refine(s) for s in scans]


def test_world_cells_follow_the_pose():
    pose = from_xyz_rpy(10.0, -2.0, 0.0, 0.0, 0.0, np.pi / 2)
    cells = world_cells(pose, 4, 1.0, 1.0)
    gx, gy = grid_coordinates(4, 1.0)
    assert (gx[0, 0], gy[0, 0]) == (1.5, 1.5)
    # turned by 90 deg: radar (1.5, 1.5) -> world (10 - 1.5, -2 + 1.5) = (8.5, -0.5) -> cell (8, -1)
    assert cells[0, 0] == cell_keys(8, -1)
    assert cells[3, 0] == cell_keys(8, -4)  # radar (-1.5, 1.5) -> world (8.5, -3.5)
    assert len(np.unique(cells)) == 16


def test_consistency_fixes_an_error_seen_from_one_pose_only_and_keeps_the_rest():
    scans = _scans()
    bad = scans[3].label.copy()
    planted = np.zeros_like(bad, bool)
    planted[20:26, 4:10] = True  # a block of wrong labels in one scan only
    bad[planted] = TREE
    scans[3] = ScanLabels(bad, scans[3].valid, scans[3].radar, scans[3].pose, RES)
    truth = _scans()
    out = _run(ConsistencyRefiner(cell_m=RES, min_votes=3, min_share=0.6), scans)
    wrong_before = bad[planted] != truth[3].label[planted]
    assert wrong_before.sum() > 20
    fixed = out[3][planted] == truth[3].label[planted]
    assert fixed[wrong_before].mean() > 0.9
    # correct labels are left alone: away from class edges nothing changes in any scan
    for k, (o, t) in enumerate(zip(out, truth)):
        interior = _interior(t.label)
        if k == 3:
            interior &= ~planted
        assert np.array_equal(o[interior], t.label[interior]), k


def _interior(label: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood has one label (away from class edges, where cell votes mix)."""
    from scipy import ndimage

    lo = ndimage.minimum_filter(label, 3, mode="nearest")
    hi = ndimage.maximum_filter(label, 3, mode="nearest")
    return lo == hi


def test_consistency_never_touches_invalid_pixels_and_needs_votes():
    scans = _scans(2)
    for s in scans:
        s.valid[:, :4] = False
        s.label[~s.valid] = 0
    out = _run(ConsistencyRefiner(cell_m=0.25, min_votes=5, min_share=0.5), scans)
    for o, s in zip(out, scans):
        assert np.array_equal(o, s.label)  # 2 scans never reach 5 votes: nothing changes
    with pytest.raises(RossConfigError, match="min_share"):
        ConsistencyRefiner(min_share=1.5)


def test_make_refiner_kinds():
    assert is_identity(None) and is_identity({"kind": "none"}) and not is_identity({"kind": "consistency"})
    assert isinstance(make_refiner({"kind": "consistency"}), ConsistencyRefiner)
    with pytest.raises(RossConfigError, match="refine.kind='sharpen'"):
        make_refiner({"kind": "sharpen"})


def _learned_case(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """A systematic transfer error for the learned refiner: bushes (low radar power) labelled as
    trees; real trees have high power. Returns (label, valid, radar, truth), each (n, 32, 32)."""
    truth = np.full((n, SIZE, SIZE), GRASS, np.uint8)
    radar = rng.integers(800, 1200, size=truth.shape).astype(np.uint16)
    for i in range(n):
        for cls, power in ((TREE, 30000), (BUSH, 3000)):
            for _ in range(2):
                r, c, h = rng.integers(4, SIZE - 4), rng.integers(4, SIZE - 4), rng.integers(2, 5)
                truth[i, r - h:r + h, c - h:c + h] = cls
                radar[i, r - h:r + h, c - h:c + h] = power
    label = np.where(truth == BUSH, TREE, truth).astype(np.uint8)
    valid = np.ones(truth.shape, bool)
    valid[:, :, :3] = False
    label[~valid] = 0
    return label, valid, radar, truth


def test_learned_refiner_learns_a_planted_error_and_keeps_correct_labels(tmp_path):
    rng = np.random.default_rng(0)
    label, valid, radar, truth = _learned_case(rng, 24)
    path = tmp_path / "seq.h5"
    with h5py.File(path, "w") as f:
        f["label"], f["valid"], f["radar"], f["truth"] = label, valid, radar, truth
    torch.manual_seed(0)
    net = learned.fit_refiner([path], steps=150, batch_size=4, crop_px=32, width=8, lr=5e-3)
    model = tmp_path / "ref.pt"
    learned.save_refiner(net, model, about="test")
    refiner = make_refiner({"kind": "learned", "model": str(model)})
    tl, tv, tr, tt = _learned_case(np.random.default_rng(1), 4)
    out = np.stack([refiner.refine(ScanLabels(tl[i], tv[i], tr[i], np.eye(4), RES)) for i in range(4)])
    planted = tv & (tt == BUSH)
    assert (out[planted] == BUSH).mean() > 0.9  # the error is fixed
    for cls in (TREE, GRASS):
        keep = tv & (tt == cls)
        assert (out[keep] == cls).mean() > 0.95  # correct labels stay
    assert np.all(out[~tv] == 0)  # invalid pixels stay void


def test_an_untrained_refiner_is_the_identity_and_bad_models_are_refused(tmp_path):
    net = learned.refiner_net(width=4).eval()
    label, valid, radar, _ = _learned_case(np.random.default_rng(2), 2)
    assert np.array_equal(learned.predict(net, label, valid, radar), label)
    (tmp_path / "x.pt").write_bytes(b"not a model")
    with pytest.raises(RossDataError, match="x.pt: not a ross label refiner"):
        learned.load_refiner(tmp_path / "x.pt")
    with pytest.raises(RossDataError, match="no shipped refiner of that name"):
        learned.load_refiner("nonexistent")
    with pytest.raises(RossDataError, match="no /truth"):
        with h5py.File(tmp_path / "nt.h5", "w") as f:
            f["label"], f["valid"], f["radar"] = label, valid, radar
        learned.fit_refiner([tmp_path / "nt.h5"], steps=1)


def test_refine_open_file_rewrites_labels_only_on_valid_pixels(tmp_path):
    scans = _scans(6)
    scans[2].label[10:14, 10:14] = BUSH
    path = tmp_path / "s.h5"
    with h5py.File(path, "w") as f:
        f.attrs["resolution_m"] = RES
        f["label"] = np.stack([s.label for s in scans])
        f["valid"] = np.stack([s.valid for s in scans])
        f["radar"] = np.stack([s.radar for s in scans])
        f["pose"] = np.stack([s.pose for s in scans])
    with h5py.File(path, "r+") as f:
        changed = refine_open_file(f, ConsistencyRefiner(cell_m=RES, min_votes=3, min_share=0.6))
        got = f["label"][2]
    assert changed >= 12 and np.all(got[11:13, 11:13] != BUSH)


def test_voxel_times_and_ages():
    vt = VoxelTimes()
    keys_a = voxel_vote(np.array([[0.1, 0.1, 0.1], [1.1, 0.1, 0.1]]), np.array([GRASS, TREE]), 0.2)
    keys_b = voxel_vote(np.array([[1.1, 0.1, 0.1], [2.1, 0.1, 0.1]]), np.array([TREE, BUSH]), 0.2)
    from ross.datasets.labelgen.vote import reduce_points

    vt.add(reduce_points(np.array([[0.1, 0.1, 0.1], [1.1, 0.1, 0.1]]), np.array([GRASS, TREE]), 0.2)[0], 0, 100)
    vt.add(reduce_points(np.array([[1.1, 0.1, 0.1], [2.1, 0.1, 0.1]]), np.array([TREE, BUSH]), 0.2)[0], 1000, 1100)
    spans = vt.spans(np.array([[0, 0, 0], [5, 0, 0], [10, 0, 0]]))
    assert spans.tolist() == [[0, 100], [0, 1100], [1000, 1100]]
    assert voxel_age_s(spans, 500).tolist() == pytest.approx([400e-6, 0.0, 500e-6])
    with pytest.raises(ValueError, match="no sweep added"):
        vt.spans(np.array([[7, 7, 7]]))
    assert len(keys_a) == len(keys_b) == 2


def test_pixel_age_is_the_least_of_its_column_and_nan_where_not_valid():
    cfg = ProjectionConfig(rule="highest")
    # two voxels in pixel (x=1, y=0) m, one in pixel (x=-1, y=0) m, grid 4 px at 1 m
    pts = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 1.0], [-0.5, 0.5, 0.0]], np.float32)
    lab = np.array([GRASS, TREE, GRASS], np.uint8)
    out = project_labels(pts, lab, 4, 1.0, cfg, None, voxel_age_s=np.array([3.0, 1.0, 7.0], np.float32))
    assert out.valid.sum() == 2
    assert np.nanmax(out.age) == 7.0 and np.nanmin(out.age) == 1.0
    assert np.isnan(out.age[~out.valid]).all()
    grown = project_labels(pts, lab, 4, 1.0, ProjectionConfig(rule="highest", valid_dilation_px=1), None,
                           voxel_age_s=np.array([3.0, 1.0, 7.0], np.float32))
    assert set(np.unique(grown.age[grown.valid]).tolist()) == {1.0, 7.0}  # grown pixels copy their source's age
    assert project_labels(pts, lab, 4, 1.0, cfg, None).age is None
