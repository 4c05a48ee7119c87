"""The pad-size gate: a detection counts only if it could be the known touchdown square at this height."""

import pytest

from companion.config import load_companion_config
from companion.perception.boxes import ground_side_m, size_plausible

F = 224.0  # 448 px through a 90 deg lens


def box_of(side_m, height_m, x0=100.0, y0=100.0):
    px = side_m * F / height_m
    return (x0, y0, x0 + px, y0 + px)


def test_the_pad_passes_at_every_height_and_a_car_or_the_whole_frame_does_not():
    for h in (12.0, 30.0, 60.0, 120.0):
        assert ground_side_m(box_of(20.0, h), h, F) == pytest.approx(20.0)
        assert size_plausible(box_of(20.0, h), h, F, 20.0, 2.0)
        assert size_plausible(box_of(12.0, h), h, F, 20.0, 2.0)  # the circle marking inside the square
        assert not size_plausible(
            box_of(6.5, h), h, F, 20.0, 2.0
        )  # a van on the road (campaign day, seed 1000003)
    assert not size_plausible(
        (0.0, 0.0, 448.0, 448.0), 30.0, F, 20.0, 2.0
    )  # the whole frame from 30 m is 60 m


def test_a_pad_cut_by_the_image_edge_is_measured_by_its_longer_side():
    px = 20.0 * F / 30.0
    assert size_plausible((440.0, 80.0, 448.0, 80.0 + px), 30.0, F, 20.0, 2.0)


def test_the_gate_is_off_without_a_height_a_pad_side_or_a_ratio():
    car = box_of(6.5, 30.0)
    assert size_plausible(car, None, F, 20.0, 2.0)
    assert size_plausible(car, 30.0, F, 0.0, 2.0)
    assert size_plausible(car, 30.0, F, 20.0, 0.0)


def test_the_shipped_config_gates_on_the_20_m_square():
    d = load_companion_config().detector
    assert (d.pad_side_m, d.size_gate_ratio) == (20.0, 2.0)
