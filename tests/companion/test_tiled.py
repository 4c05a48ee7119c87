"""Test-time tiling (the acquisition search step): crops cover the frame, boxes come back in the frame's
pixels, and an object seen whole and in crops is reported once."""

import numpy as np
import pytest

from companion.perception import load_detector
from companion.perception.boxes import box_iou_np
from companion.perception.tiled import TiledDetector, crop_windows, focus_window
from groundstation.dataset.synth import generate_tile

UNSEEN_SEED = 991


@pytest.fixture(scope="module")
def detector():
    return load_detector("models/helipad.pt")


def test_crop_windows_cover_the_frame_with_the_overlap():
    wins = crop_windows(448, 448, 2, 0.25)
    assert len(wins) == 4
    covered = np.zeros((448, 448), bool)
    for x0, y0, x1, y1 in wins:
        assert x1 - x0 == 256 and y1 - y0 == 256
        covered[y0:y1, x0:x1] = True
    assert covered.all()
    assert wins[0][2] - wins[1][0] == 64  # 25 % of the crop's side
    assert len(crop_windows(640, 480, 3, 0.2)) == 9


def test_tiled_search_finds_the_pads_the_whole_frame_finds_once_each(detector):
    tiled = TiledDetector(detector, 2)
    found = 0
    for i in range(12):
        img, truth, _ = generate_tile(UNSEEN_SEED, i)
        if len(truth) != 1:
            continue
        boxes, scores = tiled.raw_candidates(img)
        assert np.all(scores >= detector.cfg.conf_threshold)
        assert np.all(boxes[:, [0, 2]] <= 640) and np.all(boxes[:, [1, 3]] <= 640) and np.all(boxes >= 0)
        ious = box_iou_np(boxes, truth)[:, 0]
        found += bool((ious >= 0.5).any())
        assert (ious >= 0.5).sum() <= 1  # one box per pad after the merge
    assert found >= 5


def test_bad_tiling_is_refused(detector):
    with pytest.raises(ValueError, match="tiles"):
        TiledDetector(detector, 1)
    with pytest.raises(ValueError, match="overlap"):
        TiledDetector(detector, 2, overlap=1.0)


def test_the_search_has_its_own_score_floor(detector):
    img = generate_tile(UNSEEN_SEED, 0)[0]
    low = TiledDetector(detector, 2, conf_threshold=0.05).raw_candidates(img)[1]
    high = TiledDetector(detector, 2, conf_threshold=0.6).raw_candidates(img)[1]
    assert np.all(high >= 0.6) and len(high) <= len(low)
    assert np.any(low < 0.6)  # the low floor lets clutter through that the high one drops


def test_the_companion_searches_with_the_tiles_until_a_big_enough_target_is_tracked(detector):
    from companion.app import _search_detector
    from companion.config import load_companion_config
    from companion.perception.detector import EnsembleDetector
    from msgs.config import ConfigError

    cfg = load_companion_config(None, {})
    search = _search_detector(cfg, detector)
    assert isinstance(search, TiledDetector) and search.tiles == cfg.detector.search_tiles
    assert search.conf_threshold == cfg.detector.search_min_confidence
    assert _search_detector(load_companion_config(None, {"detector.search_tiles": 0}), detector) is None
    assert _search_detector(cfg, EnsembleDetector([detector, detector], detector.cfg)) is None  # logged
    with pytest.raises(ConfigError, match="search_tiles"):
        load_companion_config(None, {"detector.search_tiles": 1})


def test_the_search_step_runs_until_a_big_enough_target_is_seen_by_the_plain_detector(detector):
    from companion.app import Runtime
    from companion.config import load_companion_config
    from companion.tracking import Track

    rt = Runtime(load_companion_config(None, {}), detector)
    try:
        assert rt._searching()  # nothing tracked
        rt._target = Track(1, (100.0, 100.0, 200.0, 200.0), 0.9, None, True, 0)
        assert not rt._searching()  # a 100 px pad seen on this frame: the plain detector
        rt._target = Track(1, (100.0, 100.0, 130.0, 130.0), 0.9, None, True, 0)
        assert rt._searching()  # under search_below_px (48): still the crops
        rt._target = Track(1, (100.0, 100.0, 200.0, 200.0), 0.9, None, True, 1)
        assert rt._searching()  # the plain detector missed it on the last frame: the crops look again
    finally:
        rt.vision.shutdown()


def test_the_focus_crop_is_a_tile_centred_on_the_target_inside_the_frame():
    assert focus_window(448, 448, 2, 0.25, (200.0, 210.0, 232.0, 242.0)) == (88, 98, 344, 354)
    assert focus_window(448, 448, 2, 0.25, (0.0, 430.0, 10.0, 448.0)) == (0, 192, 256, 448)  # shifted in
    assert focus_window(100, 80, 2, 0.25, (40.0, 30.0, 60.0, 50.0))[2:] <= (100, 80)


def test_a_tracked_target_is_searched_through_one_crop_around_it(detector):
    """Two network inputs instead of five, and the pad the tiles find is found through the crop too."""
    tiled = TiledDetector(detector, 2)
    assert len(tiled.windows(448, 448)) == 5 and len(tiled.windows(448, 448, (10.0, 10.0, 40.0, 40.0))) == 2
    found_tiles = found_focus = 0
    for i in range(12):
        img, truth, _ = generate_tile(UNSEEN_SEED, i)
        if len(truth) != 1:
            continue
        found_tiles += bool((box_iou_np(tiled.raw_candidates(img)[0], truth)[:, 0] >= 0.5).any())
        boxes, _ = tiled.raw_candidates(img, focus=tuple(float(v) for v in truth[0]))
        found_focus += bool((box_iou_np(boxes, truth)[:, 0] >= 0.5).any())
    assert found_focus >= found_tiles - 1 and found_focus >= 5


def test_the_companion_focuses_only_when_asked_and_a_target_is_tracked(detector):
    from companion.app import Runtime
    from companion.config import load_companion_config
    from companion.perception.integrate import Shot
    from companion.tracking import Track

    small = Track(1, (100.0, 100.0, 130.0, 130.0), 0.9, None, True, 0)
    rt = Runtime(load_companion_config(None, {}), detector)
    try:
        rt._target = small
        assert rt._searching() and rt._focus(True) is None  # off by default: all the tiles
    finally:
        rt.vision.shutdown()
    rt = Runtime(load_companion_config(None, {"detector.search_focus": True}), detector)
    try:
        assert rt._focus(True) is None  # nothing tracked: all the tiles
        rt._target = small
        assert rt._focus(True) == (100.0, 100.0, 130.0, 130.0) and rt._focus(False) is None
        shot = Shot(np.zeros((448, 448, 3), np.uint8), None, None, None)
        dets = rt._detect(shot, 224.0, True, rt._focus(True))
        assert isinstance(dets, list)
    finally:
        rt.vision.shutdown()
