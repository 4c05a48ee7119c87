"""Attitude conventions shared by the simulator and the companion (numpy; no simulator imports).

Quaternions are body-to-NED, scalar first (w, x, y, z), as in MAVLink's ATTITUDE_QUATERNION; Euler angles
are the aerospace ZYX sequence (yaw, then pitch, then roll), in radians. Used for host-side geometry
(camera rendering, pixel-to-ground rays) and, through ``xp``, by the vehicle's trim solver; the batched
JAX step has its own layout-aware rotation (sitl/vehicle/forces.py), checked against this one in tests.
"""

from __future__ import annotations

import numpy as np


def quat_to_rot(q_wxyz, name: str = "quaternion") -> np.ndarray:
    """Body-to-NED rotation matrix of a quaternion (scalar first); normalises the input.

    Raises ValueError naming ``name`` and the value for a non-finite or zero quaternion."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    norm = np.linalg.norm(q) if q.shape == (4,) else np.nan
    if not np.isfinite(norm) or norm < 1e-9:
        raise ValueError(f"{name} (w, x, y, z) must be 4 finite values, not all zero; got {q_wxyz!r}")
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def euler_to_quat(roll_rad, pitch_rad, yaw_rad, xp=np):
    """Scalar-first quaternion of ZYX Euler angles (rad). ``xp`` is the array module: ``jax.numpy`` for
    traced angles (the vehicle's trim solver differentiates through this)."""
    cr, sr = xp.cos(roll_rad / 2), xp.sin(roll_rad / 2)
    cp, sp = xp.cos(pitch_rad / 2), xp.sin(pitch_rad / 2)
    cy, sy = xp.cos(yaw_rad / 2), xp.sin(yaw_rad / 2)
    return xp.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )
