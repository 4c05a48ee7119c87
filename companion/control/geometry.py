"""Camera-to-NED geometry for the downward camera (axes as in the msgs/camera.py docstring).

The camera looks along body +z; image x runs along body +y (right wing) and image y along body -x
(towards the tail), so the top of the image points to the nose. A pixel's ray is rotated into local
NED with the full attitude (roll, pitch, yaw) and intersected with flat ground ``height_m`` below the
camera. Simplification: the camera sits at the vehicle's reference point (a lever arm of a metre or
two changes the ground point by less than the detector's noise at landing heights) and the ground
around the pad is flat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msgs import attitude
from msgs.attitude import quat_to_rot


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels and the image size."""

    fx: float
    fy: float
    cx: float
    cy: float
    width_px: int
    height_px: int

    def __post_init__(self) -> None:
        if self.fx <= 0 or self.fy <= 0 or self.width_px <= 0 or self.height_px <= 0:
            raise ValueError(f"Intrinsics: fx, fy and the image size must be positive, got {self}")


def euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, float, float, float]:
    """ZYX (yaw, pitch, roll) Euler angles -> quaternion wxyz, the aerospace convention, as a tuple."""
    w, x, y, z = attitude.euler_to_quat(roll_rad, pitch_rad, yaw_rad)
    return float(w), float(x), float(y), float(z)


def yaw_of(q_wxyz: tuple[float, float, float, float]) -> float:
    """Heading (rad, from north towards east) of a body-to-NED quaternion."""
    r = quat_to_rot(q_wxyz)
    return float(np.arctan2(r[1, 0], r[0, 0]))


def pixel_to_body_ray(u_px: float, v_px: float, k: Intrinsics) -> np.ndarray:
    """Unnormalised ray in body axes (x fwd, y right, z down) through pixel (u, v)."""
    return np.array([-(v_px - k.cy) / k.fy, (u_px - k.cx) / k.fx, 1.0])


def ground_offset_ned(
    u_px: float, v_px: float, k: Intrinsics, q_wxyz: tuple[float, float, float, float], height_m: float
) -> np.ndarray | None:
    """North/east offset (m) from the vehicle to the ground point imaged at (u, v).

    None when the ray does not reach the ground ahead (it points at or above the horizon).
    """
    ray_ned = quat_to_rot(q_wxyz) @ pixel_to_body_ray(u_px, v_px, k)
    if ray_ned[2] <= 1e-6:
        return None
    return ray_ned[:2] * (height_m / ray_ned[2])


def ned_to_pixel(
    offset_ned_m: np.ndarray, k: Intrinsics, q_wxyz: tuple[float, float, float, float]
) -> tuple[float, float] | None:
    """Inverse of ``ground_offset_ned`` for a 3-vector NED offset from the camera (for tests/tools)."""
    body = quat_to_rot(q_wxyz).T @ np.asarray(offset_ned_m, dtype=float)
    if body[2] <= 1e-9:
        return None
    return float(k.cx + k.fx * body[1] / body[2]), float(k.cy - k.fy * body[0] / body[2])
