"""ross.sim: the off-road digital twin (world, trajectory, LIDAR, RADAR, IMU, truth).

Entry point: :func:`generate` (also the ``ross sim`` command).
"""

from __future__ import annotations

from ross.sim.generator import generate

__all__ = ["generate"]
