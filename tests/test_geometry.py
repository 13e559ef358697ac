"""SE(3) helpers and pose interpolation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from ross.errors import RossDataError
from ross.geometry import (
    absolute_trajectory_error,
    from_xyz_rpy,
    interpolate_poses,
    invert,
    is_rigid,
    relative_pose_error,
    require_rigid,
    se2,
    to_xyz_rpy,
    transform_points,
)


def test_invert_and_transform_points_roundtrip() -> None:
    T = from_xyz_rpy(1.0, -2.0, 0.5, 0.1, -0.2, 1.3)
    pts = np.random.default_rng(0).normal(size=(50, 3))
    back = transform_points(invert(T), transform_points(T, pts))
    np.testing.assert_allclose(back, pts, atol=1e-12)
    np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(to_xyz_rpy(T), [1.0, -2.0, 0.5, 0.1, -0.2, 1.3], atol=1e-12)


def test_invert_takes_se2_and_stacks() -> None:
    c, s = np.cos(0.7), np.sin(0.7)
    T2 = np.array([[c, -s, 3.0], [s, c, -1.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(invert(T2) @ T2, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(invert(T2)[:2, 2], -T2[:2, :2].T @ T2[:2, 2], atol=1e-12)
    stack = np.stack([from_xyz_rpy(1.0, 2.0, 3.0, 0.1, 0.2, 0.3), np.eye(4)])
    np.testing.assert_allclose(invert(stack) @ stack, np.stack([np.eye(4)] * 2), atol=1e-12)


def test_naming_convention_maps_from_into() -> None:
    # T_radar_lidar maps lidar points into the radar frame: a lidar 1 m behind the radar
    # sees the radar's origin at x = +1 in its own frame.
    T_radar_lidar = se2(-1.0, 0.0, 0.0)
    np.testing.assert_allclose(transform_points(T_radar_lidar, np.array([[1.0, 0.0, 0.0]])), [[0.0, 0.0, 0.0]])


def test_rigidity_checks() -> None:
    assert is_rigid(from_xyz_rpy(0, 0, 0, 0.3, 0.2, 0.1))
    reflection = np.diag([1.0, -1.0, 1.0, 1.0])
    assert not is_rigid(reflection)
    assert not is_rigid(np.eye(3))
    with pytest.raises(RossDataError, match="T_test"):
        require_rigid(reflection, "T_test")


def test_interpolate_poses_midpoint_slerp_and_linear() -> None:
    t = np.array([0, 1_000_000], dtype=np.int64)
    poses = np.stack([se2(0, 0, 0), se2(2.0, 4.0, np.pi / 2)])
    mid = interpolate_poses(t, poses, np.array([500_000]))[0]
    np.testing.assert_allclose(mid[:3, 3], [1.0, 2.0, 0.0], atol=1e-12)
    yaw = Rotation.from_matrix(mid[:3, :3]).as_euler("xyz")[2]
    assert yaw == pytest.approx(np.pi / 4)
    np.testing.assert_allclose(interpolate_poses(t, poses, t), poses, atol=1e-12)


def test_interpolate_poses_refuses_extrapolation() -> None:
    t = np.array([0, 10], dtype=np.int64)
    poses = np.stack([np.eye(4), np.eye(4)])
    with pytest.raises(RossDataError, match="outside"):
        interpolate_poses(t, poses, np.array([11]))


def test_trajectory_errors_zero_for_identical_and_positive_for_offset() -> None:
    poses = np.stack([se2(i * 0.5, 0.1 * i**2, 0.05 * i) for i in range(10)])
    assert absolute_trajectory_error(poses, poses) == pytest.approx(0.0, abs=1e-12)
    assert relative_pose_error(poses, poses) == pytest.approx((0.0, 0.0), abs=1e-9)
    drift = poses.copy()
    drift[:, 0, 3] += np.linspace(0, 1, 10)
    assert absolute_trajectory_error(drift, poses) == pytest.approx(np.sqrt(np.mean(np.linspace(0, 1, 10) ** 2)))
    assert relative_pose_error(drift, poses)[0] > 0.1


def test_angle_distance_wraps() -> None:
    from ross.geometry import angle_distance

    np.testing.assert_allclose(angle_distance(np.array([0.1, 6.2, np.pi]), np.array([6.2, 0.1, -np.pi])),
                               [2 * np.pi - 6.1, 2 * np.pi - 6.1, 0.0], atol=1e-12)
