import numpy as np
import pytest

from companion.tracking import Sort, TargetSelector, iou_matrix


def det(cx, cy, w=40.0, h=40.0, conf=0.9):
    return ((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2), conf, None)


def confirmed(tracks):
    return [t for t in tracks if t.confirmed]


def test_iou_matrix_known_values():
    a = np.array([[0, 0, 10, 10]])
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [20, 20, 30, 30]])
    np.testing.assert_allclose(iou_matrix(a, b), [[1.0, 50 / 150, 0.0]])


def test_confirmed_only_after_min_hits():
    sort = Sort(max_age=10, min_hits=3, iou_threshold=0.3)
    assert not confirmed(sort.update([det(100, 100)]))
    assert not confirmed(sort.update([det(101, 100)]))
    assert len(confirmed(sort.update([det(102, 100)]))) == 1


def test_track_survives_missed_detections_up_to_max_age_then_dies():
    sort = Sort(max_age=5, min_hits=3, iou_threshold=0.3)
    for _ in range(4):
        tid = confirmed(sort.update([det(200, 150)]))
    tid = tid[0].track_id if tid else None
    for k in range(5):  # 5 missed frames: still alive, still confirmed, coasting
        tracks = sort.update([])
        assert [t.track_id for t in confirmed(tracks)] == [tid], k
        assert tracks[0].time_since_update == k + 1
    assert sort.update([]) == []  # the 6th miss exceeds max_age


def test_track_reacquired_after_gap_keeps_id_and_follows_motion():
    sort = Sort(max_age=10, min_hits=3, iou_threshold=0.3)
    # moving 4 px/frame to the right: the constant-velocity prediction carries it over a 3-frame gap
    for k in range(8):
        tracks = sort.update([det(100 + 4 * k, 200)])
    tid = confirmed(tracks)[0].track_id
    for _ in range(3):
        tracks = sort.update([])
    coast = tracks[0].box_xyxy_px
    assert (coast[0] + coast[2]) / 2 == pytest.approx(100 + 4 * 10, abs=3.0)
    tracks = sort.update([det(100 + 4 * 11, 200)])
    assert [t.track_id for t in tracks] == [tid]


def test_two_pads_keep_their_ids_when_detections_come_in_any_order():
    sort = Sort(max_age=10, min_hits=3, iou_threshold=0.3)
    rng = np.random.default_rng(0)
    ids_by_side: dict[str, int] = {}
    for k in range(12):
        dets = [det(100 + k, 100), det(300 - k, 300, w=60, h=60)]
        if rng.random() < 0.5:
            dets.reverse()
        for t in confirmed(sort.update(dets)):
            side = "left" if (t.box_xyxy_px[0] + t.box_xyxy_px[2]) / 2 < 200 else "right"
            assert ids_by_side.setdefault(side, t.track_id) == t.track_id
    assert len(set(ids_by_side.values())) == 2


def test_ids_belong_to_the_instance():
    a, b = Sort(), Sort()
    for _ in range(3):
        ta = a.update([det(50, 50)])
        tb = b.update([det(300, 300)])
    assert ta[0].track_id == tb[0].track_id == 1


def test_target_selector_picks_nearest_centre_and_holds_it():
    sort, sel = Sort(max_age=3, min_hits=2, iou_threshold=0.3), TargetSelector()
    centre = (224.0, 224.0)
    for _ in range(3):
        tracks = sort.update([det(230, 220), det(120, 120)])
    target = sel.select(tracks, centre)
    assert target is not None and abs(target.box_xyxy_px[0] + 20 - 230) < 2
    held = target.track_id
    # the target drifts away, the other pad comes near the centre: the lock is held
    for k in range(1, 11):
        tracks = sort.update([det(230 + 8 * k, 220), det(120 + 8 * k, 120 + 8 * k)])
        assert sel.select(tracks, centre).track_id == held
    assert len(confirmed(tracks)) == 2
    # the locked track disappears for longer than max_age: the lock moves on
    for _ in range(5):
        tracks = sort.update([det(200, 200)])
    assert sel.select(tracks, centre).track_id != held


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="iou_threshold"):
        Sort(iou_threshold=1.5)
