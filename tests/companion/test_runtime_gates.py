"""The companion runtime's gates between the detector and SORT, on one frame: the pad-size gate and the
pad hint each drop what they rule out and count it; without a hint nothing is dropped for where it lies;
the boxes of one pad that are left merge into one. The detector is a stand-in that returns fixed boxes
(what is under test is the runtime's handling)."""

from __future__ import annotations

import asyncio
import time
from types import SimpleNamespace

import numpy as np

from companion.app import Runtime
from companion.camera.frames import DecodedFrame
from companion.config import load_companion_config
from companion.control.geometry import Intrinsics, euler_to_quat, ned_to_pixel
from companion.perception.detector import Detection
from msgs.companion import FrameDetections

K = Intrinsics(224.0, 224.0, 224.0, 224.0, 448, 448)
POS = np.array([-20.0, 30.0, -100.0])  # 100 m up, the pad at home and the rooftop helipad both in view
Q = euler_to_quat(0.0, 0.0, 0.3)


def box_on(ground_ne_m, side_m=20.0):
    u, v = ned_to_pixel(np.array([*ground_ne_m, 0.0]) - POS, K, Q)
    half = 0.5 * side_m * K.fx / -POS[2]
    return (u - half, v - half, u + half, v + half)


class FixedDetector:
    def __init__(self, boxes, scores=None):
        self.boxes = boxes
        self.scores = scores or [0.9] * len(boxes)

    def detect(self, image_bgr):
        return [Detection(b, s) for b, s in zip(self.boxes, self.scores, strict=True)]


def perceive(overrides: dict, boxes=None, scores=None) -> Runtime:
    if boxes is None:  # pad, rooftop helipad, van
        boxes = [box_on((0.0, 0.0)), box_on((-70.0, 85.0), 15.0), box_on((10.0, 5.0), 3.0)]
    cfg = load_companion_config(overrides={"detector.search_tiles": 0, **overrides})
    rt = Runtime(cfg, FixedDetector(boxes, scores))
    rt.source = SimpleNamespace(stamps_on_autopilot_clock=False)
    published = []
    rt.detections_pub = SimpleNamespace(put=published.append)
    t = rt.link.telemetry
    t.q_wxyz, t.pos_ned_m = Q, POS
    frame = DecodedFrame(1, 0, np.zeros((448, 448, 3), np.uint8), K, time.monotonic())
    try:
        asyncio.run(rt._perceive(frame))
    finally:
        rt.vision.shutdown(wait=True)
    assert len(published) == 1
    rt.published = FrameDetections.decode(published[0])  # what went to SORT, as the recordings get it
    return rt


def test_without_a_hint_only_the_size_gate_drops():
    rt = perceive({})
    assert (rt.size_rejected, rt.hint_rejected) == (1, 0)  # the van
    assert len(rt.published.boxes_px) == 2


def test_with_a_hint_the_rooftop_helipad_is_dropped_too():
    rt = perceive({"detector.pad_hint_ne_m": [3.0, -2.0]})
    assert (rt.size_rejected, rt.hint_rejected) == (1, 1)
    assert len(rt.published.boxes_px) == 1
    assert np.allclose(rt.published.boxes_px[0], box_on((0.0, 0.0)), atol=1e-3)
    rt = perceive({"detector.pad_hint_ne_m": [-70.0, 85.0]})  # told the other helipad: the pad is dropped
    assert rt.hint_rejected == 1


def test_the_boxes_of_one_pad_merge_into_one_between_them():
    """The pad's marking boxed inside it (14 m of 20) and the pad boxed with its pavement, off its centre
    (28 m): one pad, one box, on the marking's centre with the score-weighted mean size; the rooftop
    helipad 110 m away stays a box of its own."""
    boxes = [box_on((0.0, 0.0), 14.0), box_on((2.0, 3.0), 28.0), box_on((-70.0, 85.0), 15.0)]
    rt = perceive({}, boxes, [0.9, 0.3, 0.8])
    assert (rt.size_rejected, rt.hint_rejected, rt.merged) == (0, 0, 1)
    assert len(rt.published.boxes_px) == 2
    a, b = np.array(boxes[0]), np.array(boxes[1])
    side = (0.9 * (a[2:] - a[:2]) + 0.3 * (b[2:] - b[:2])) / 1.2
    centre = 0.5 * (a[:2] + a[2:])
    assert np.allclose(rt.published.boxes_px[0], [*(centre - side / 2), *(centre + side / 2)], atol=1e-3)
    assert rt.published.confidences[0] == 0.9  # the best member's score
    assert np.allclose(rt.published.boxes_px[1], boxes[2], atol=1e-3)


def test_merging_can_be_turned_off():
    boxes = [box_on((0.0, 0.0), 14.0), box_on((0.0, 0.0), 28.0)]
    rt = perceive({"detector.merge_iou": 1.0, "detector.merge_nested_ios": 0.0}, boxes, [0.9, 0.3])
    assert rt.merged == 0 and len(rt.published.boxes_px) == 2
