"""Merging the boxes of one pad (``merge_same_pad``): nested and overlapping boxes become one, centred on
the best and of their score-weighted mean size; boxes of other objects stay apart, and either rule can
be turned off."""

from __future__ import annotations

import numpy as np
import pytest

from companion.perception.boxes import box_ios_np, box_iou_np, merge_same_pad

PAD = (100.0, 100.0, 200.0, 200.0)
MARKING = (115.0, 115.0, 185.0, 185.0)  # the touchdown circle's box inside the pad's
PAVED = (80.0, 70.0, 230.0, 220.0)  # the pad with its pavement
OTHER = (300.0, 40.0, 380.0, 120.0)


def test_intersection_over_the_smaller_box():
    ios = box_ios_np(np.array([PAD, MARKING]), np.array([MARKING, OTHER]))
    assert ios[0, 0] == pytest.approx(1.0) and ios[1, 0] == pytest.approx(1.0)
    assert ios[0, 1] == 0.0 and ios[1, 1] == 0.0
    assert box_iou_np(PAD, MARKING)[0, 0] == pytest.approx(0.49)  # plain NMS at 0.5 keeps both
    half_in = (150.0, 100.0, 250.0, 200.0)
    assert box_ios_np(PAD, half_in)[0, 0] == pytest.approx(0.5)
    assert box_ios_np(PAD, (0.0, 0.0, 0.0, 0.0))[0, 0] == 0.0  # an empty box overlaps nothing


def test_nested_boxes_of_one_pad_become_their_weighted_mean():
    boxes = np.array([MARKING, OTHER, PAD, PAVED])
    scores = np.array([0.9, 0.6, 0.5, 0.3])
    merged, s, best = merge_same_pad(boxes, scores, 0.3, 0.8)
    assert merged.shape == (2, 4) and list(best) == [0, 1]
    side = (0.9 * 70.0 + 0.5 * 100.0 + 0.3 * 150.0) / 1.7  # the weighted mean size ...
    assert np.allclose(merged[0], [150 - side / 2, 150 - side / 2, 150 + side / 2, 150 + side / 2])
    # ... about the best box's centre (150, 150), not the pavement's (155, 145)
    assert np.allclose(merged[1], OTHER)
    assert list(s) == [0.9, 0.6]


def test_overlapping_boxes_merge_by_iou_and_the_rules_turn_off():
    shifted = (110.0, 105.0, 210.0, 205.0)  # IoU 0.75 with the pad, 0.86 inside it: not nested at 0.9
    both = np.array([PAD, shifted]), np.array([0.8, 0.4])
    assert len(merge_same_pad(*both, 0.5, 0.0)[0]) == 1  # by IoU alone
    assert len(merge_same_pad(*both, 1.0, 0.9)[0]) == 2  # IoU off, not nested enough
    nested = np.array([PAD, MARKING]), np.array([0.8, 0.4])
    assert len(merge_same_pad(*nested, 0.5, 0.8)[0]) == 1  # IoU 0.49, but nested
    assert len(merge_same_pad(*nested, 0.5, 0.0)[0]) == 2  # nesting off: plain NMS's answer


def test_best_first_and_nothing_lost():
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 400, (12, 2))
    boxes = np.hstack([xy, xy + rng.uniform(10, 60, (12, 2))])
    scores = rng.uniform(0.2, 1.0, 12)
    merged, s, best = merge_same_pad(boxes, scores, 0.3, 0.8)
    assert np.all(np.diff(s) <= 0) and len(set(best)) == len(best)
    assert np.allclose(s, scores[best])
    assert len(merge_same_pad(boxes[:0], scores[:0], 0.3, 0.8)[0]) == 0
    one = merge_same_pad(boxes[:1], scores[:1], 0.3, 0.8)
    assert np.allclose(one[0], boxes[:1]) and one[2].tolist() == [0]
