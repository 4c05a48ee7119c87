"""``companion/detections``: one message per camera frame the companion looked at."""

import pytest

from msgs import FrameDetections, Keys, MessageError


def test_roundtrip_with_and_without_a_track():
    d = FrameDetections(seq=7, stamp_us=700_000, boxes_px=((1.0, 2.0, 30.0, 40.0), (5.5, 6, 7, 8)),
                        confidences=(0.9, 0.3), track_id=3, track_box_px=(1.0, 2.0, 30.0, 40.0))  # fmt: skip
    assert FrameDetections.decode(d.encode()) == d
    empty = FrameDetections(seq=0, stamp_us=0)
    assert FrameDetections.decode(empty.encode()) == empty


def test_bad_messages_are_refused_with_the_field():
    with pytest.raises(MessageError, match="equal length"):
        FrameDetections.decode(b'{"seq": 1, "stamp_us": 2, "boxes_px": [[0, 0, 1, 1]], "confidences": []}')
    with pytest.raises(MessageError, match="stamp_us"):
        FrameDetections.decode(b'{"seq": 1, "stamp_us": -5}')


def test_key():
    assert Keys.for_instance(2).companion_detections == "vtol/3/companion/detections"
