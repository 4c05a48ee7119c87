"""The pad hint: with the landing site's surveyed position, a detection counts only if its box centre,
cast onto the ground with the frame's pose, lies within the hint's radius."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from companion.config import DetectorConfig, load_companion_config
from companion.control.geometry import Intrinsics, euler_to_quat, ned_to_pixel
from companion.perception.pad_hint import PadHint

K = Intrinsics(224.0, 224.0, 224.0, 224.0, 448, 448)  # 448 px through a 90 deg lens


def box_around(ground_ne_m, pos_ned_m, q, half_px=10.0):
    """An image box centred where the ground point ``ground_ne_m`` is seen from ``pos_ned_m``."""
    offset = np.array([ground_ne_m[0], ground_ne_m[1], 0.0]) - np.asarray(pos_ned_m)
    u, v = ned_to_pixel(offset, K, q)
    return (u - half_px, v - half_px, u + half_px, v + half_px)


@pytest.mark.parametrize(
    "pos, euler",
    [
        ((30.0, -25.0, -110.0), (0.0, 0.0, 0.0)),
        ((-38.0, 12.0, -80.0), (math.radians(6), math.radians(-4), math.radians(130))),
        ((5.0, 40.0, -25.0), (math.radians(-8), math.radians(3), math.radians(-70))),
    ],
)
def test_the_pad_is_admitted_and_a_helipad_110_m_away_is_not_from_any_pose(pos, euler):
    q = euler_to_quat(*euler)
    hint = PadHint(2.0, -3.0, 40.0)  # the survey a few metres off the pad at home
    pad = box_around((0.0, 0.0), pos, q)
    assert hint.distance_m(pad, K, q, np.array(pos), -pos[2]) == pytest.approx(math.hypot(2.0, 3.0), abs=1e-6)
    assert hint.admits(pad, K, q, np.array(pos), -pos[2])
    roof = (-70.0, 85.0)  # the town's rooftop helipad
    if ned_to_pixel(np.array([*roof, 0.0]) - np.array(pos), K, q) is not None:
        assert not hint.admits(box_around(roof, pos, q), K, q, np.array(pos), -pos[2])


def test_the_radius_is_the_limit():
    q = euler_to_quat(0.0, 0.0, 0.0)
    pos = np.array([0.0, 0.0, -100.0])
    hint = PadHint(0.0, 0.0, 40.0)
    assert hint.admits(box_around((39.0, 0.0), pos, q), K, q, pos, 100.0)
    assert not hint.admits(box_around((41.0, 0.0), pos, q), K, q, pos, 100.0)


def test_the_radius_grows_with_the_height_as_the_casts_error_does():
    """15 m at the ground plus 0.2 m per metre of height (the companion's defaults): a roof 30 m from the
    survey (the vertiport's terminal beside its pad) is dropped when seen from 25 m, where the cast is good
    to a few metres, and passes from 100 m up, where the gate must carry the cast's error."""
    d = DetectorConfig.model_validate({"pad_hint_ne_m": [0.0, 0.0]})
    hint = PadHint.from_config(d)
    assert (hint.radius_at(0.0), hint.radius_at(25.0), hint.radius_at(120.0)) == pytest.approx(
        (15.0, 20.0, 39.0)
    )
    q = euler_to_quat(0.0, 0.0, math.radians(30))
    for height, admitted in ((25.0, False), (100.0, True)):
        pos = np.array([5.0, 12.0, -height])
        roof = box_around((0.0, 30.0), pos, q)
        assert hint.admits(roof, K, q, pos, height) is admitted
        assert hint.admits(box_around((4.0, -6.0), pos, q), K, q, pos, height)  # off the survey, on the pad
    fixed = PadHint(0.0, 0.0, 40.0, 0.0)
    assert fixed.radius_at(0.0) == fixed.radius_at(120.0) == 40.0


def test_a_frame_without_a_pose_is_not_gated():
    hint = PadHint(0.0, 0.0, 1.0)
    box = (0.0, 0.0, 10.0, 10.0)
    q = euler_to_quat(0.0, 0.0, 0.0)
    assert hint.distance_m(box, K, None, np.zeros(3), 50.0) is None
    assert hint.admits(box, K, None, np.zeros(3), 50.0)
    assert hint.admits(box, K, q, None, 50.0)
    assert hint.admits(box, K, q, np.zeros(3), None)
    assert hint.admits(box, K, q, np.zeros(3), 0.0)


def test_the_companion_is_not_told_unless_its_config_says_so():
    assert PadHint.from_config(load_companion_config().detector) is None
    d = DetectorConfig.model_validate({"pad_hint_ne_m": [12.5, -4.0], "pad_hint_radius_m": 30})
    assert PadHint.from_config(d) == PadHint(12.5, -4.0, 30.0, 0.2)


@pytest.mark.parametrize(
    "bad",
    [{"pad_hint_ne_m": [1.0]}, {"pad_hint_ne_m": [1.0, 2.0, 3.0]}, {"pad_hint_ne_m": "home"},
     {"pad_hint_radius_m": 0.0}, {"pad_hint_radius_m": -5.0}, {"pad_hint_radius_per_m": -0.1}],
)  # fmt: skip
def test_a_malformed_hint_is_refused_at_start_up(bad):
    with pytest.raises(ValidationError, match="pad_hint"):
        DetectorConfig.model_validate(bad)
