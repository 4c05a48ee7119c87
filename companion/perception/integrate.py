"""Multi-frame integration of dark frames: a per-pixel temporal median of the last N frames, then a
robust contrast stretch, for the detector to look at while the camera is nearly still.

At night in rain each frame carries its own rain streaks and sensor noise, while the pad, its lights and
the veil that rain and fog lay over everything stay put. The median of N frames from a still camera
keeps what stays and drops what changes (streaks are thin and short-lived: at most one or two of five
frames hold a streak at a given pixel); the veil, a contrast loss toward the airlight that is nearly
uniform for a downward camera at one height, is then undone by mapping the 1st-99th percentile of the
integrated frame's brightness (max of B, G, R) to black and ``white`` of full scale. Camera ISPs do the
same things (temporal noise reduction, local tone mapping); what is new here is only where it is used.

The frames are aligned to the newest one before the median: for a downward camera over flat ground,
two views of the ground are related by the plane homography that the vehicle's positions, heights and
attitudes at the two frames give (``ground_homography``), so the integration goes on while the vehicle
moves, tilts and turns. Only frames darker than ``dark_below`` (mean max(B, G, R) in [0, 1]) are
integrated, and only while the view moved less than ``max_shift_px`` over the window (beyond that, the
alignment's errors from a pose that is not exactly at the frame's time would smear the pad) and every
frame of the window has a pose; any other frame passes unchanged. The result is on the newest frame's
pixel grid and at its time, so detections on it are used as that frame's.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

from msgs.attitude import quat_to_rot

STRETCH_LOW_PCT = 1.0
STRETCH_HIGH_PCT = 99.0
INTEGRATE_WHITE = 0.6  # the default white level of the stretch (companion config detector.integrate_white)
# pixel indices -> the pinhole's coordinates (pixel centres at i + 0.5), and back
_CENTRE = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])
_TO_INDEX = np.linalg.inv(_CENTRE)


@dataclass(frozen=True)
class Shot:
    """One frame and where the camera was when it was taken (None where telemetry had nothing)."""

    image_bgr: np.ndarray
    pos_ned_m: np.ndarray | None
    q_wxyz: tuple[float, float, float, float] | None
    height_m: float | None


def temporal_median(frames: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of an odd number of same-shape uint8 frames (3 and 5 by min/max networks)."""
    n = len(frames)
    if n % 2 == 0 or n < 1:
        raise ValueError(f"temporal_median: need an odd number of frames, got {n}")
    if n == 1:
        return frames[0]
    if n == 3:
        a, b, c = frames
        return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
    if n == 5:
        a, b, c, d, e = frames
        lo1, hi1, lo2, hi2 = np.minimum(a, b), np.maximum(a, b), np.minimum(c, d), np.maximum(c, d)
        # the smaller pair minimum and the larger pair maximum cannot be the median: drop both
        j, k = np.maximum(lo1, lo2), np.minimum(hi1, hi2)
        return np.maximum(np.minimum(j, k), np.minimum(np.maximum(j, k), e))
    return np.partition(np.stack(frames), n // 2, axis=0)[n // 2]


def contrast_stretch(img_bgr: np.ndarray, white: float) -> np.ndarray:
    """Map the 1st-99th percentile of max(B, G, R) (on a 1-in-16 pixel sample) to 0 and ``white`` x 255."""
    v = np.maximum(np.maximum(img_bgr[::4, ::4, 0], img_bgr[::4, ::4, 1]), img_bgr[::4, ::4, 2])
    lo, hi = np.percentile(v, (STRETCH_LOW_PCT, STRETCH_HIGH_PCT))
    gain = 255.0 * white / max(float(hi - lo), 1.0)
    lut = np.clip((np.arange(256, dtype=np.float32) - np.float32(lo)) * np.float32(gain) + 0.5, 0, 255)
    return cv2.LUT(img_bgr, lut.astype(np.uint8))


def mean_brightness(img_bgr: np.ndarray) -> float:
    """Mean of max(B, G, R) in [0, 1] (the low-light tone curve's measure), on a 1-in-16 pixel sample."""
    s = img_bgr[::4, ::4]
    return float(np.maximum(np.maximum(s[:, :, 0], s[:, :, 1]), s[:, :, 2]).mean()) / 255.0


def pixel_to_body(k) -> np.ndarray:
    """3x3: homogeneous pixel (u, v, 1) -> ray in body axes (the camera looks along body +z, image x
    along body +y, image y along body -x; companion/control/geometry.py)."""
    return np.array([[0.0, -1.0 / k.fy, k.cy / k.fy], [1.0 / k.fx, 0.0, -k.cx / k.fx], [0.0, 0.0, 1.0]])


def ground_homography(old: Shot, new: Shot, k) -> np.ndarray:
    """3x3 homography taking pixels of ``old`` to where the same flat-ground point is in ``new``.

    A ground point seen along ``r = R_old M p`` (NED) lies at ``C_old + r h_old / r_z``; relative to the
    new camera that is proportional to ``(I + d e_z^T / h_old) r`` with ``d = C_old - C_new``, so
    ``H = M^-1 R_new^T (I + d e_z^T / h_old) R_old M``."""
    m = pixel_to_body(k)
    d = np.asarray(old.pos_ned_m, dtype=np.float64) - np.asarray(new.pos_ned_m, dtype=np.float64)
    shift = np.eye(3) + np.outer(d, (0.0, 0.0, 1.0)) / float(old.height_m)
    h = np.linalg.inv(m) @ quat_to_rot(new.q_wxyz).T @ shift @ quat_to_rot(old.q_wxyz) @ m
    return h / h[2, 2]


def _posed(s: Shot) -> bool:
    return s.pos_ned_m is not None and s.q_wxyz is not None and s.height_m is not None and s.height_m > 0.5


def view_shift_px(old: Shot, new: Shot, k, homography: np.ndarray | None = None) -> float:
    """How far the image's corners and centre moved between two shots (px, the largest); inf if a pose is
    missing. ``homography``: ``ground_homography(old, new, k)`` if the caller has it already."""
    if not (_posed(old) and _posed(new)):
        return math.inf
    w, h = 2.0 * k.cx, 2.0 * k.cy
    pts = np.array([[0.0, 0.0, 1.0], [w, 0.0, 1.0], [0.0, h, 1.0], [w, h, 1.0], [k.cx, k.cy, 1.0]])
    q = pts @ (ground_homography(old, new, k) if homography is None else homography).T
    if np.any(q[:, 2] <= 1e-9):
        return math.inf
    return float(np.max(np.hypot(q[:, 0] / q[:, 2] - pts[:, 0], q[:, 1] / q[:, 2] - pts[:, 1])))


class DarkFrameIntegrator:
    """Keeps the last ``frames`` shots; :meth:`push` returns the image to detect on and whether it is an
    integrated one (see the module docstring). ``frames`` 0 or 1: off, every frame passes unchanged."""

    def __init__(
        self, frames: int, dark_below: float, max_shift_px: float, white: float = INTEGRATE_WHITE
    ) -> None:
        if frames not in (0, 1) and frames % 2 == 0:
            raise ValueError(f"integrate frames must be 0 (off) or odd, got {frames}")
        if not 0.0 < white <= 1.0:
            raise ValueError(f"integrate white must be in (0, 1], got {white}")
        self.frames = frames
        self.dark_below = dark_below
        self.max_shift_px = max_shift_px
        self.white = white
        self._shots: deque[Shot] = deque(maxlen=max(frames, 1))
        self.integrated = 0  # frames detected on as an integration

    @property
    def enabled(self) -> bool:
        return self.frames > 1

    def push(self, shot: Shot, k) -> tuple[np.ndarray, bool]:
        """``k``: the frame's pinhole intrinsics (fx, fy, cx, cy in px)."""
        if not self.enabled:
            return shot.image_bgr, False
        if self._shots and self._shots[-1].image_bgr.shape != shot.image_bgr.shape:
            self._shots.clear()
        self._shots.append(shot)
        if len(self._shots) < self.frames or mean_brightness(shot.image_bgr) >= self.dark_below:
            return shot.image_bgr, False
        older = list(self._shots)[:-1]
        if not all(_posed(s) for s in self._shots):
            return shot.image_bgr, False
        # each homography once, for the shift test and the warp
        homographies = [ground_homography(s, shot, k) for s in older]
        if (
            max(view_shift_px(s, shot, k, hm) for s, hm in zip(older, homographies, strict=True))
            > self.max_shift_px
        ):
            return shot.image_bgr, False
        h, w = shot.image_bgr.shape[:2]
        aligned = [
            cv2.warpPerspective(s.image_bgr, _TO_INDEX @ hm @ _CENTRE, (w, h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
            for s, hm in zip(older, homographies, strict=True)
        ]  # fmt: skip
        aligned.append(shot.image_bgr)
        self.integrated += 1
        return contrast_stretch(temporal_median(aligned), self.white), True
