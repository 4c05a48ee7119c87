"""Pinhole geometry of the downward camera: pose, ground homography, projection and the truth box.

Frames: NED world; body FRD; camera (x right, y down in the image, z along the optical axis) with
image x along body +y and image y along body -x, so the image top points to the nose (msgs/camera.py).
Image coordinates are continuous: the image spans [0, W] x [0, H] and pixel i covers [i, i + 1), so
``cx = W / 2``; OpenCV's warp works on pixel centres, hence the half-pixel shift in ``warp_matrix``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msgs.attitude import euler_to_quat, quat_to_rot

__all__ = ["CameraPose", "Pinhole", "euler_to_quat", "polygon_box", "quat_to_rot", "rodrigues", "warp_matrix"]

# camera axes expressed in body axes: rows are camera x, y, z
R_CAM_FROM_BODY = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
_HALF_PIXEL = np.array([[1.0, 0.0, -0.5], [0.0, 1.0, -0.5], [0.0, 0.0, 1.0]])
MIN_HEIGHT_M = 0.05  # the lens never goes below the ground in the renderer


@dataclass(frozen=True)
class Pinhole:
    width_px: int
    height_px: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, width_px: int, height_px: int, fov_h_deg: float) -> Pinhole:
        f = (width_px / 2) / np.tan(np.deg2rad(fov_h_deg) / 2)
        return cls(width_px, height_px, float(f), float(f), width_px / 2, height_px / 2)

    @property
    def k(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def unit_rays(self, step_px: int = 1) -> np.ndarray:
        """Unit rays in the camera frame through pixel centres, every ``step_px`` pixels: (h, w, 3) float32."""
        u = np.arange(step_px / 2, self.width_px, step_px)
        v = np.arange(step_px / 2, self.height_px, step_px)
        uu, vv = np.meshgrid((u - self.cx) / self.fx, (v - self.cy) / self.fy)
        rays = np.stack([uu, vv, np.ones_like(uu)], axis=-1)
        return (rays / np.linalg.norm(rays, axis=-1, keepdims=True)).astype(np.float32)


def rodrigues(omega: np.ndarray, dt_s: float) -> np.ndarray:
    """Rotation by the angle vector ``omega * dt_s`` (body rates over a short interval)."""
    v = np.asarray(omega, dtype=np.float64) * dt_s
    th = float(np.linalg.norm(v))
    if th < 1e-12:
        return np.eye(3)
    k = v / th
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * kx + (1 - np.cos(th)) * kx @ kx


@dataclass(frozen=True)
class CameraPose:
    """``r_cam_ned`` takes NED vectors into the camera frame; ``center_ned_m`` is the lens position."""

    r_cam_ned: np.ndarray
    center_ned_m: np.ndarray

    @classmethod
    def of_vehicle(cls, pos_ned_m, r_ned_body: np.ndarray, mount_body_m) -> CameraPose:
        c = np.asarray(pos_ned_m, dtype=np.float64) + r_ned_body @ np.asarray(mount_body_m, dtype=np.float64)
        c[2] = min(c[2], -MIN_HEIGHT_M)
        return cls(R_CAM_FROM_BODY @ r_ned_body.T, c)

    @property
    def height_m(self) -> float:
        return float(-self.center_ned_m[2])

    def ground_homography(self, pin: Pinhole) -> np.ndarray:
        """3x3 map of ground (north, east, 1) at down = 0 to continuous image coordinates."""
        c = self.center_ned_m
        m = np.array([[1.0, 0.0, -c[0]], [0.0, 1.0, -c[1]], [0.0, 0.0, -c[2]]])
        return pin.k @ self.r_cam_ned @ m

    def project(self, pin: Pinhole, pts_ned_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Image coordinates (N, 2) and depth along the optical axis (N,) of NED points."""
        p = (np.asarray(pts_ned_m, dtype=np.float64) - self.center_ned_m) @ self.r_cam_ned.T
        z = p[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([pin.fx * p[:, 0] / z + pin.cx, pin.fy * p[:, 1] / z + pin.cy], axis=1)
        return uv, z

    def down_cosines(self, rays_cam: np.ndarray) -> np.ndarray:
        """Down (NED z) component of each unit camera ray (..., 3): 0 at the horizon, 1 straight down."""
        return rays_cam @ self.r_cam_ned[:, 2].astype(np.float32)


def warp_matrix(pin: Pinhole, pose: CameraPose, ground_from_texel: np.ndarray) -> np.ndarray:
    """Texel (col, row) -> OpenCV pixel-centre image coordinates, for ``cv2.warpPerspective``."""
    return _HALF_PIXEL @ pose.ground_homography(pin) @ ground_from_texel


def _clip_near(pts_cam: np.ndarray, near: float = 0.05) -> np.ndarray:
    """Clip a convex polygon (camera frame, N x 3) to z >= near (Sutherland-Hodgman, one plane)."""
    out = []
    n = len(pts_cam)
    for i in range(n):
        a, b = pts_cam[i], pts_cam[(i + 1) % n]
        if a[2] >= near:
            out.append(a)
        if (a[2] >= near) != (b[2] >= near):
            t = (near - a[2]) / (b[2] - a[2])
            out.append(a + t * (b - a))
    return np.array(out).reshape(-1, 3)


def polygon_box(pin: Pinhole, pose: CameraPose, corners_ned_m: np.ndarray):
    """Image box (x0, y0, x1, y1) of a ground polygon, clipped to the image; None when out of view."""
    cam = (np.asarray(corners_ned_m, dtype=np.float64) - pose.center_ned_m) @ pose.r_cam_ned.T
    cam = _clip_near(cam)
    if len(cam) < 3:
        return None
    u = pin.fx * cam[:, 0] / cam[:, 2] + pin.cx
    v = pin.fy * cam[:, 1] / cam[:, 2] + pin.cy
    x0, x1 = max(float(u.min()), 0.0), min(float(u.max()), float(pin.width_px))
    y0, y1 = max(float(v.min()), 0.0), min(float(v.max()), float(pin.height_px))
    if x1 - x0 <= 0.0 or y1 - y0 <= 0.0:
        return None
    return (x0, y0, x1, y1)
