"""ross.sim: the off-road digital twin (world, trajectory, LIDAR, RADAR, IMU, truth).

Entry point: :func:`ross.sim.generate.generate` (also ``ross sim``).
"""

from __future__ import annotations


def generate(out_dir, preset: str = "default", seed: int = 0, overrides=()):  # noqa: ANN001
    """See :func:`ross.sim.generate.generate` (imported lazily)."""
    from ross.sim.generate import generate as _generate

    return _generate(out_dir, preset=preset, seed=seed, overrides=overrides)
