"""Geometry of the rendered image against closed-form pinhole predictions, on the pad alone.

The scene is the pad on plain ground, lit by a clean condition (no noise, glare or vignetting), with
the lens at the vehicle origin, so pixel extents can be compared with the pinhole model to < 2%.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sitl.camera import Camera, euler_to_quat, load_camera_config
from sitl.world import get_world, load_world_config

CLEAN = """
description: test condition, day light, no weather, no glare
lighting: {sun: 1.0, sky: 0.25}
weather: {visibility_m: 1.0e6}
bloom_strength: 0.0
"""
TLOF_M = 20.0


@pytest.fixture(scope="module")
def cam(tmp_path_factory) -> Camera:
    d = tmp_path_factory.mktemp("conditions")
    (d / "clean.yaml").write_text(CLEAN)
    cfg = load_camera_config(
        overrides={
            "mount_body_m": [0.0, 0.0, 0.0],
            "sensor.read_noise": 0.0,
            "sensor.full_well": 1e12,
            "sensor.vignetting": 0.0,
        }
    )
    world = get_world(load_world_config(overrides={"surroundings": False}))
    return Camera(cfg, world, condition="clean", seed=0, conditions_dir=d)


def _tlof_mask(cam: Camera, pos, euler_deg) -> tuple[np.ndarray, object]:
    """Pixels of the dark grey touchdown surface: darker than halfway to the light apron, and not green."""
    q = euler_to_quat(*np.deg2rad(euler_deg))
    frame = cam.render(pos, q, [0, 0, 0], [0, 0, 0], 0.0)
    bgr = frame.image_bgr.astype(np.float32)
    gray = bgr.mean(axis=2)
    neutral = bgr[..., 1] - np.minimum(bgr[..., 0], bgr[..., 2]) < 20.0
    pose = cam.pose(pos, q)
    (u_t, v_t), (u_a, v_a) = pose.project(cam.pinhole, np.array([[8.0, 0.0, 0.0], [14.0, 0.0, 0.0]]))[0]
    thr = 0.5 * (gray[int(v_t), int(u_t)] + gray[int(v_a), int(u_a)])
    mask = ((gray < thr) & neutral).astype(np.uint8)
    return cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0, frame  # drop texture specks


def _extent(mask: np.ndarray) -> tuple[int, int, int, int]:
    cols = np.flatnonzero(mask.any(axis=0))
    rows = np.flatnonzero(mask.any(axis=1))
    return cols[0], rows[0], cols[-1] + 1, rows[-1] + 1


def test_pad_spans_predicted_pixels_at_known_altitude(cam):
    for alt in (20.0, 30.0, 40.0):
        mask, _ = _tlof_mask(cam, [0.0, 0.0, -alt], (0, 0, 0))
        x0, y0, x1, y1 = _extent(mask)
        predicted = cam.pinhole.fx * TLOF_M / alt
        assert abs((x1 - x0) - predicted) <= 0.02 * predicted, (alt, x1 - x0, predicted)
        assert abs((y1 - y0) - predicted) <= 0.02 * predicted, (alt, y1 - y0, predicted)


def test_roll_right_shifts_pad_right_by_predicted_amount(cam):
    alt, roll = 40.0, np.deg2rad(10.0)
    level, _ = _tlof_mask(cam, [0.0, 0.0, -alt], (0, 0, 0))
    rolled, _ = _tlof_mask(cam, [0.0, 0.0, -alt], (10.0, 0, 0))
    f, cx = cam.pinhole.fx, cam.pinhole.cx

    def u(e):  # image column of ground east offset e seen from height alt, rolled right by `roll`
        return cx + f * (e * np.cos(roll) + alt * np.sin(roll)) / (-e * np.sin(roll) + alt * np.cos(roll))

    x0, _, x1, _ = _extent(rolled)
    assert abs(x0 - u(-TLOF_M / 2)) <= 1.5 and abs(x1 - u(TLOF_M / 2)) <= 1.5, (x0, x1, u(-10), u(10))
    lx0, _, lx1, _ = _extent(level)
    shift = (x0 + x1) / 2 - (lx0 + lx1) / 2
    assert shift > 0.9 * f * np.tan(roll), shift  # the belly faces left, so the ground slides right


def test_truth_box_matches_rendered_pad_extent(cam):
    for pos, euler in (([4.0, -6.0, -35.0], (8.0, -6.0, 30.0)), ([-12.0, 9.0, -60.0], (-5.0, 4.0, -70.0))):
        mask, frame = _tlof_mask(cam, pos, euler)
        assert frame.pad_box_px is not None
        measured = _extent(mask)
        assert np.allclose(measured, frame.pad_box_px, atol=1.5), (measured, frame.pad_box_px)


def test_image_top_is_the_nose(cam):
    q_north = euler_to_quat(0.0, 0.0, 0.0)
    q_east = euler_to_quat(0.0, 0.0, np.pi / 2)
    box = cam.pad_box([-15.0, 0.0, -40.0], q_north)  # pad 15 m ahead of a north-facing vehicle
    assert box is not None and (box[1] + box[3]) / 2 < cam.pinhole.cy - 50
    box = cam.pad_box([-15.0, 0.0, -40.0], q_east)  # facing east, the pad (north) is on the left
    assert box is not None and (box[0] + box[2]) / 2 < cam.pinhole.cx - 50


def test_pad_out_of_view_gives_no_box(cam):
    q = euler_to_quat(0.0, 0.0, 0.0)
    assert cam.render([200.0, 0.0, -20.0], q, [0, 0, 0], [0, 0, 0], 0.0).pad_box_px is None
    assert cam.pad_box([0.0, 0.0, -20.0], euler_to_quat(0.0, np.deg2rad(120.0), 0.0)) is None


def test_bad_pose_is_refused_with_a_clear_error(cam):
    with pytest.raises(ValueError, match="quat_wxyz"):
        cam.render([0.0, 0.0, -20.0], [0, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0.0)
    with pytest.raises(ValueError, match="pos_ned_m"):
        cam.render([0.0, np.nan, -20.0], [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0.0)
