"""Dark-frame integration (companion/perception/integrate.py): what it keeps, what it drops, when it runs."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from companion.control.geometry import Intrinsics, euler_to_quat, ned_to_pixel
from companion.perception.integrate import (
    DarkFrameIntegrator,
    Shot,
    contrast_stretch,
    ground_homography,
    temporal_median,
    view_shift_px,
)

LEVEL = (1.0, 0.0, 0.0, 0.0)
K = Intrinsics(224.0, 224.0, 224.0, 224.0, 448, 448)  # 90 deg across 448 px
K2 = Intrinsics(112.0, 112.0, 112.0, 112.0, 224, 224)


@pytest.mark.parametrize("n", [1, 3, 5, 7])
def test_temporal_median_is_the_per_pixel_median(n):
    rng = np.random.default_rng(n)
    frames = [rng.integers(0, 256, (17, 23, 3), dtype=np.uint8) for _ in range(n)]
    got = temporal_median(frames)
    assert got.dtype == np.uint8 and got.shape == frames[0].shape
    assert np.array_equal(got, np.median(np.stack(frames), axis=0).astype(np.uint8))


def test_temporal_median_refuses_an_even_count():
    with pytest.raises(ValueError, match="odd"):
        temporal_median([np.zeros((2, 2, 3), np.uint8)] * 4)


def _dark_scene(rng: np.random.Generator) -> np.ndarray:
    """A dark frame: a dim square on a darker ground, a veil, one frame's streaks and noise."""
    img = np.full((96, 96, 3), 20.0)
    img[32:64, 32:64] = 34.0
    img = img * 0.7 + 0.3 * img.mean()  # the veil: contrast lost toward the mean
    for _ in range(40):  # streaks: bright, thin, different in every frame
        x, y = rng.integers(0, 90, 2)
        img[y : y + 6, x] = 120.0
    img += rng.normal(0, 2.0, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_integration_drops_the_streaks_and_restores_the_contrast():
    rng = np.random.default_rng(0)
    integ = DarkFrameIntegrator(5, dark_below=0.25, max_shift_px=40.0)
    pos = np.array([0.0, 0.0, -60.0])
    for k in range(5):
        frame = _dark_scene(rng)
        out, integrated = integ.push(Shot(frame, pos, LEVEL, 60.0), K)
        assert integrated == (k == 4)  # only once the window is full
    assert integ.integrated == 1
    single = frame.astype(float)
    outf = out.astype(float)
    # the streaks are gone: almost no pixel far above the scene's level
    assert (single > 100).mean() > 0.02 and (outf > 200).mean() < 0.002
    # the square stands out from the ground by much more than it did in one frame
    contrast_one = single[36:60, 36:60].mean() - np.median(single[:24, :24])
    contrast_out = outf[36:60, 36:60].mean() - np.median(outf[:24, :24])
    assert contrast_out > 4 * contrast_one


def test_bright_frames_fast_motion_and_missing_poses_pass_unchanged():
    rng = np.random.default_rng(1)
    bright = np.full((48, 48, 3), 180, np.uint8)
    integ = DarkFrameIntegrator(3, dark_below=0.25, max_shift_px=40.0)
    for _ in range(3):
        out, integrated = integ.push(Shot(bright, np.zeros(3), LEVEL, 60.0), K)
    assert out is bright and not integrated

    integ = DarkFrameIntegrator(3, dark_below=0.25, max_shift_px=40.0)
    for k in range(3):  # 8 m sideways per frame at 60 m: ~30 px per frame through f = 224 px
        frame = _dark_scene(rng)
        out, integrated = integ.push(Shot(frame, np.array([8.0 * k, 0.0, -60.0]), LEVEL, 60.0), K)
    assert out is frame and not integrated and integ.integrated == 0

    integ = DarkFrameIntegrator(3, dark_below=0.25, max_shift_px=40.0)
    for _ in range(3):  # no telemetry: the motion is unknown, so nothing is integrated
        frame = _dark_scene(rng)
        out, integrated = integ.push(Shot(frame, None, None, None), K)
    assert not integrated

    off = DarkFrameIntegrator(0, dark_below=0.25, max_shift_px=40.0)
    frame = _dark_scene(rng)
    assert off.push(Shot(frame, np.zeros(3), LEVEL, 60.0), K) == (frame, False)


def _shot(pos, q=LEVEL, image=None):
    img = np.zeros((1, 1, 3), np.uint8) if image is None else image
    return Shot(img, np.array(pos, float), q, float(-pos[2]))


def test_the_ground_homography_matches_the_camera_geometry():
    old = _shot([0.0, 0.0, -60.0], euler_to_quat(0.03, -0.05, 0.4))
    new = _shot([2.0, -1.5, -57.0], euler_to_quat(-0.02, 0.04, 0.55))
    h = ground_homography(old, new, K)
    for ground in ([5.0, 3.0, 0.0], [-20.0, 14.0, 0.0], [1.0, -25.0, 0.0]):
        uv_old = ned_to_pixel(np.array(ground) - old.pos_ned_m, K, old.q_wxyz)
        uv_new = ned_to_pixel(np.array(ground) - new.pos_ned_m, K, new.q_wxyz)
        p = h @ np.array([*uv_old, 1.0])
        assert p[:2] / p[2] == pytest.approx(uv_new, abs=1e-6)
    assert ground_homography(old, old, K) == pytest.approx(np.eye(3))
    assert view_shift_px(old, old, K) == pytest.approx(0.0, abs=1e-9)
    # 1 m sideways at 60 m through f = 224 px: the whole view moves 224 / 60 px
    assert view_shift_px(_shot([0.0, 0.0, -60.0]), _shot([0.6, 0.8, -60.0]), K) == pytest.approx(224 / 60)
    assert view_shift_px(old, Shot(old.image_bgr, None, LEVEL, 60.0), K) == math.inf


def test_a_moving_camera_is_aligned_before_the_median():
    """A bright square on dark ground seen from a camera that slides, sinks and turns between frames:
    aligned, the median keeps it sharp and where the newest frame has it."""
    poses = [([-1.2, 0.5, -40.0], 0.30), ([-0.6, 0.2, -40.5], 0.33), ([0.0, 0.0, -41.0], 0.36)]
    square = np.array([[-4.0, -4.0], [4.0, -4.0], [4.0, 4.0], [-4.0, 4.0]])
    integ = DarkFrameIntegrator(3, dark_below=0.25, max_shift_px=40.0)
    for pos, yaw in poses:
        q = euler_to_quat(0.0, 0.0, yaw)
        img = np.full((224, 224, 3), 10, np.uint8)
        corners = [ned_to_pixel(np.array([*c, 0.0]) - np.array(pos), K2, q) for c in square]
        cv2.fillConvexPoly(img, np.round(np.array(corners) - 0.5).astype(np.int32), (60, 60, 60))
        out, integrated = integ.push(_shot(pos, q, img), K2)
    assert integrated
    lit_new, lit_out = img[:, :, 0] > 30, out[:, :, 0] > 60
    assert (lit_new ^ lit_out).sum() < 0.1 * lit_new.sum()  # the same square, not a smear of three


def test_contrast_stretch_maps_the_percentiles_and_refuses_bad_settings():
    rng = np.random.default_rng(2)
    img = rng.integers(40, 61, (64, 64, 3), dtype=np.uint8)
    out = contrast_stretch(img, 0.6)
    assert out.min() == 0 and 150 <= out.max() <= 160
    with pytest.raises(ValueError, match="odd"):
        DarkFrameIntegrator(4, 0.25, 40.0)
    with pytest.raises(ValueError, match="white"):
        DarkFrameIntegrator(5, 0.25, 40.0, white=0.0)
