"""The detector scored on SITL camera frames per condition and 20 m altitude band, against the truth boxes.

Poses and noise are seeded, so the figures are fixed for a given model: the shipped day-trained model
must find the pad in some daytime frames and do no better at night (the domain gap of the paper).
The renderer is the real one; frame counts are small.
"""

import json

import numpy as np
import pytest

from groundstation.perception.evaluate_cli import main
from groundstation.perception.sitl_frames import (
    ALTITUDE_BANDS_M,
    band_name,
    false_on_pad,
    sample_poses,
    score_frame,
    size_gate_filter,
    visible_fraction,
)

BANDS = {band_name(b) for b in ALTITUDE_BANDS_M}


def test_bands_are_20_m_wide_up_to_120_m():
    assert ALTITUDE_BANDS_M[-1][1] == 120.0
    assert all(hi - lo <= 20.0 for lo, hi in ALTITUDE_BANDS_M)
    assert all(a[1] == b[0] for a, b in zip(ALTITUDE_BANDS_M[:-1], ALTITUDE_BANDS_M[1:], strict=True))
    for lo, hi in ALTITUDE_BANDS_M:
        heights = [-p[2] for p, _ in sample_poses(50, (lo, hi), 0)]
        assert lo <= min(heights) and max(heights) <= hi


def test_score_frame_counts_one_match_and_charges_the_rest():
    truth = (100.0, 100.0, 140.0, 140.0)
    boxes = np.array(
        [[101.0, 99.0, 141.0, 139.0], [102.0, 100.0, 140.0, 141.0], [300.0, 300.0, 330.0, 330.0]]
    )
    scores = np.array([0.9, 0.6, 0.4])
    assert score_frame(boxes, scores, truth, counted=True) == (True, 0.9, 2)  # a duplicate and the distractor
    assert score_frame(boxes[2:], scores[2:], truth, counted=True) == (False, 0.0, 1)
    # a pad mostly out of view: a detection of it is neither credited nor charged
    assert score_frame(boxes[:1], scores[:1], truth, counted=False) == (False, 0.0, 0)
    assert score_frame(boxes, scores, None, counted=False) == (False, 0.0, 3)
    # of the two false ones, the duplicate is on the pad, the distractor is not; a box on the marking is
    marking = np.array([[112.0, 112.0, 128.0, 128.0]])
    assert false_on_pad(boxes, truth, counted=True) == 1
    assert (
        false_on_pad(marking, truth, counted=True) == 1
        and score_frame(marking, scores[:1], truth, True)[2] == 1
    )
    assert false_on_pad(boxes[2:], truth, counted=True) == 0 and false_on_pad(boxes, None, counted=False) == 0


def test_the_size_gate_keeps_what_could_be_the_pad_and_drops_vans_and_whole_frames():
    """The companion's gate (20 m pad, ratio 2) at 60 m with fx = 160 px: the pad is 53 px wide; a 6 m
    van (16 px) and a 60 m block (160 px) are no pad; order and scores of the kept boxes are kept."""
    fx, h = 160.0, 60.0
    px = lambda m: m * fx / h  # noqa: E731
    boxes = np.array(
        [[10.0, 10.0, 10 + px(20), 10 + px(18)], [50.0, 50.0, 50 + px(6), 50 + px(3)], [0.0, 0.0, px(60), px(60)],
         [100.0, 100.0, 100 + px(12), 100 + px(12)]]
    )  # fmt: skip
    scores = np.array([0.9, 0.8, 0.7, 0.3])
    kept, kept_scores = size_gate_filter(boxes, scores, h, fx)
    assert kept.tolist() == boxes[[0, 3]].tolist() and kept_scores.tolist() == [0.9, 0.3]
    empty, _ = size_gate_filter(boxes[:0], scores[:0], h, fx)
    assert empty.shape == (0, 4)


def test_visible_fraction_of_the_pad():
    from sitl.camera import Camera, euler_to_quat

    cam = Camera.from_config()
    q = euler_to_quat(0.0, 0.0, 0.0)
    over = np.array([0.0, 0.0, -60.0])
    assert visible_fraction(cam, over, q, cam.pad_box(over, q)) == pytest.approx(1.0)
    edge = np.array([0.0, 41.2, -40.0])  # the pad's centre near the image's left edge
    frac = visible_fraction(cam, edge, q, cam.pad_box(edge, q))
    assert 0.2 < frac < 0.8
    away = np.array([0.0, 100.0, -20.0])
    assert visible_fraction(cam, away, q, cam.pad_box(away, q)) == 0.0


def test_evaluate_on_sitl_frames_per_condition_and_band(tmp_path):
    report = tmp_path / "sitl.json"
    argv = ["--model", "models/helipad.pt", "--sitl", "day,night", "--sitl-frames-per-band", "5"]
    assert main([*argv, "--report", str(report)]) == 0
    out = json.loads(report.read_text())
    sitl = out["sitl_frames"]
    assert out["world_seed"] == 7  # configs/world.yaml's town
    assert set(sitl) == {"day", "night"}
    for cond in ("day", "night"):
        assert set(sitl[cond]) == BANDS | {"all", "probe"}
        assert sitl[cond]["all"]["frames"] == 5 * len(BANDS)
        assert sitl[cond]["all"]["frames_in_view"] > 0
        for name in BANDS | {"all"}:
            band = sitl[cond][name]
            assert 0.0 <= band["precision"] <= 1.0
            assert band["false_per_frame"] >= 0.0
            assert (
                band["false_on_pad_per_frame"] + band["false_on_distractor_per_frame"]
                <= band["false_per_frame"]
            )
            if band["false_per_frame"] == 0.0:
                assert band["precision"] == 1.0
            if band["frames_in_view"]:
                assert 0.0 <= band["recall"] <= 1.0
                assert 0.0 <= band["mean_confidence"] <= 1.0
        probe = sitl[cond]["probe"]
        assert probe["pos_ned_m"] == [40.0, 40.0, -120.0]
        assert probe["pad_box_px"] is not None  # the pad is in view from the probe point
        assert 0.0 <= probe["confidence"] <= 1.0
    assert sitl["day"]["all"]["recall"] > 0.0
    assert sitl["night"]["all"]["recall"] <= sitl["day"]["all"]["recall"]
    assert sitl["night"]["all"]["mean_confidence"] <= sitl["day"]["all"]["mean_confidence"]
    assert (tmp_path / "sitl.recall.png").stat().st_size > 0


def test_the_size_gate_only_takes_detections_away(tmp_path):
    """--size-gate scores what the companion's tracker is given: the same frames, a subset of the boxes."""
    argv = ["--model", "models/helipad.pt", "--sitl", "day", "--sitl-frames-per-band", "4"]
    out = {}
    for gate in (False, True):
        report = tmp_path / f"g{gate}.json"
        assert main([*argv, *(["--size-gate"] if gate else []), "--report", str(report)]) == 0
        out[gate] = json.loads(report.read_text())
        assert out[gate]["size_gate"] is gate
    for name in BANDS | {"all"}:
        free, gated = out[False]["sitl_frames"]["day"][name], out[True]["sitl_frames"]["day"][name]
        assert gated["frames"] == free["frames"] and gated["frames_in_view"] == free["frames_in_view"]
        assert gated["false_per_frame"] <= free["false_per_frame"]
        assert 0.0 <= gated["false_on_pad_per_frame"] <= gated["false_per_frame"]
        if free["frames_in_view"]:
            assert gated["recall"] <= free["recall"]


def test_a_held_out_town_layout_keeps_the_pad_and_changes_the_frames(tmp_path):
    from sitl.camera import Camera, euler_to_quat

    q = euler_to_quat(0.0, 0.0, 0.3)
    pos = np.array([25.0, -30.0, -90.0])  # the town around the pad fills most of the view
    home, held_out = Camera.from_config(), Camera.from_config(world_overrides={"seed": 11})
    assert home.pad_box(pos, q) == held_out.pad_box(pos, q)
    a = home.render(pos, q, np.zeros(3), np.zeros(3), 0.0).image_bgr.astype(np.int16)
    b = held_out.render(pos, q, np.zeros(3), np.zeros(3), 0.0).image_bgr.astype(np.int16)
    assert np.abs(a - b).mean() > 5.0

    report = tmp_path / "held_out.json"
    argv = [
        "--model",
        "models/helipad.pt",
        "--sitl",
        "day",
        "--sitl-frames-per-band",
        "2",
        "--world-seed",
        "11",
    ]
    assert main([*argv, "--report", str(report), "--plot", str(tmp_path / "r.png")]) == 0
    out = json.loads(report.read_text())
    assert out["world_seed"] == 11
    assert set(out["sitl_frames"]["day"]) == BANDS | {"all", "probe"}
    assert (tmp_path / "r.png").stat().st_size > 0


def test_dark_frame_integration_finds_the_pad_in_night_rain_where_single_frames_do_not(tmp_path):
    """The companion's dark-frame integration on still poses (5 consecutive camera frames each): the
    night-weather fine-tune finds the pad at 20-80 m in night rain in more frames than from one frame."""
    argv = ["--model", "models/helipad_robust.pt", "--sitl", "night_rain", "--sitl-frames-per-band", "8"]
    found = {}
    for n in (0, 5):
        report = tmp_path / f"i{n}.json"
        assert main([*argv, "--integrate-frames", str(n), "--report", str(report)]) == 0
        out = json.loads(report.read_text())
        assert out["integrate_frames"] == n
        bands = [out["sitl_frames"]["night_rain"][band_name(b)] for b in ALTITUDE_BANDS_M[1:4]]
        found[n] = sum(b["recall"] * b["frames_in_view"] for b in bands)
    assert found[5] >= found[0] + 3


def test_an_even_integration_window_is_refused(capsys):
    from groundstation.validate import precheck_evaluate
    from msgs.cli import UsageError

    with pytest.raises(UsageError, match="--integrate-frames"):
        precheck_evaluate(["--model", "models/helipad.pt", "--sitl", "night", "--integrate-frames", "4"])


def test_the_confidence_sweep_rescores_the_same_detections(tmp_path):
    """--conf-sweep: at the model's own floor the sweep repeats the plain figures; higher floors only
    take detections away (recall and false detections never rise)."""
    report = tmp_path / "sweep.json"
    argv = ["--model", "models/helipad.pt", "--sitl", "day", "--sitl-frames-per-band", "4"]
    assert main([*argv, "--conf-sweep", "0.9,0.25,0.5", "--report", str(report)]) == 0
    out = json.loads(report.read_text())
    assert out["conf_sweep"] == [0.25, 0.5, 0.9]
    day = out["sitl_frames"]["day"]
    assert set(day) == BANDS | {"all", "probe", "conf_sweep"}
    sweep = day["conf_sweep"]
    assert list(sweep) == ["0.25", "0.50", "0.90"]
    for name in BANDS | {"all"}:
        assert sweep["0.25"][name] == day[name]
        for lo, hi in (("0.25", "0.50"), ("0.50", "0.90")):
            a, b = sweep[lo][name], sweep[hi][name]
            assert b["frames"] == a["frames"] and b["frames_in_view"] == a["frames_in_view"]
            assert b["false_per_frame"] <= a["false_per_frame"]
            if a["frames_in_view"]:
                assert b["recall"] <= a["recall"]
    assert (tmp_path / "sweep.recall.png").stat().st_size > 0


def test_a_confidence_sweep_below_the_models_floor_is_refused(tmp_path):
    argv = ["--model", "models/helipad.pt", "--sitl", "day", "--sitl-frames-per-band", "1"]
    with pytest.raises(
        ValueError, match="--conf-sweep: got 0.1 .*at or above the detector's own score floor 0.25"
    ):
        main([*argv, "--conf-sweep", "0.1"])
    with pytest.raises(ValueError, match="--conf-sweep: got '0.5,x'"):
        main([*argv, "--conf-sweep", "0.5,x"])


def test_the_companion_view_searches_where_the_plain_detector_sees_no_pad_sized_box(tmp_path):
    """--companion-view: gated plain detections where one is at least search_below_px, else the search
    step; every frame is counted once, the high band's small pads go to the search."""
    report = tmp_path / "view.json"
    argv = ["--model", "models/helipad.pt", "--sitl", "day", "--sitl-frames-per-band", "3"]
    assert main([*argv, "--companion-view", "--report", str(report)]) == 0
    out = json.loads(report.read_text())
    assert out["companion_view"] is True and out["size_gate"] is True
    assert out["frames"] == 3 * len(BANDS) + 5  # the bands' frames and the probe's
    assert 3 <= out["searched_frames"] < out["frames"]  # 100-120 m: a 20 m pad is under 48 px
    with pytest.raises(ValueError, match="--companion-view.*companion's own search step"):
        main([*argv, "--companion-view", "--search-tiles", "2"])


def test_the_rooftop_helipad_is_located_in_the_frame():
    """false_on_distractor counts boxes centred on the rooftop helipad's square, never one on the pad."""
    from groundstation.perception.sitl_frames import distractor_box, false_on_distractor
    from sitl.camera import Camera, euler_to_quat

    cam = Camera.from_config(condition="day", seed=0)
    q = euler_to_quat(0.0, 0.0, 0.0)
    d = cam.world.cfg.distractor
    above = np.array([d.north_m, d.east_m, -60.0])
    box = distractor_box(cam, above, q)
    assert box is not None
    cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
    assert abs(cx - cam.pinhole.cx) < 2 and abs(cy - cam.pinhole.cy) < 2  # straight below
    side = cam.pinhole.fx * d.size_m / 60.0  # the lens sits a little below the vehicle's origin
    assert box[2] - box[0] == pytest.approx(side, rel=0.05)
    assert distractor_box(cam, np.array([0.0, 0.0, -20.0]), q) is None  # over the pad, 110 m away
    on_it = np.array([[cx - 5, cy - 5, cx + 5, cy + 5], [0.0, 0.0, 10.0, 10.0]])
    assert false_on_distractor(on_it, None, box) == 1
    assert false_on_distractor(on_it, None, None) == 0
    assert false_on_distractor(on_it, on_it[0], box) == 0  # a box that is the pad is no false detection


def test_the_pad_hint_admits_the_rendered_pad_and_drops_the_rooftop_helipad():
    """The companion's pad hint on the SITL camera's own truth boxes: the pad's box, seen from a yawed pose
    at the top of the start box, casts onto home; the rooftop helipad's, 110 m away, is ignored."""
    from companion.perception.pad_hint import PadHint
    from groundstation.perception.sitl_frames import distractor_box
    from sitl.camera import Camera, euler_to_quat

    cam = Camera.from_config(condition="day", seed=0)
    hint = PadHint(0.0, 0.0, 40.0)
    d = cam.world.cfg.distractor
    for pos, yaw in (((-30.0, 35.0, -115.0), 2.2), ((10.0, -20.0, -60.0), -0.7), ((-60.0, 70.0, -90.0), 0.4)):
        pos, q = np.array(pos), euler_to_quat(0.0, 0.0, yaw)
        frame = cam.render(pos, q, np.zeros(3), np.zeros(3), 0.0)
        if frame.pad_box_px is not None:  # a box cut by the image's edge has its centre off the pad's
            b = frame.pad_box_px
            cut = min(b[0], b[1]) <= 0 or max(b[2], b[3]) >= cam.pinhole.width_px
            assert hint.distance_m(b, cam.pinhole, q, pos, -pos[2]) < (0.1 * -pos[2] if cut else 3.0)
        roof = distractor_box(cam, pos, q)
        if roof is not None:
            assert hint.distance_m(roof, cam.pinhole, q, pos, -pos[2]) == pytest.approx(
                float(np.hypot(d.north_m, d.east_m)), abs=8.0
            )
            assert not hint.admits(roof, cam.pinhole, q, pos, -pos[2])
    assert frame.pad_box_px is not None and roof is not None  # the last pose sees both


def test_the_companion_view_with_a_pad_hint_only_takes_detections_away(tmp_path):
    argv = ["--model", "models/helipad.pt", "--sitl", "day", "--sitl-frames-per-band", "3",
            "--companion-view"]  # fmt: skip
    plain, hinted = tmp_path / "plain.json", tmp_path / "hint.json"
    assert main([*argv, "--report", str(plain)]) == 0
    assert main([*argv, "--pad-hint", "3,-4,40", "--report", str(hinted)]) == 0
    a, b = (json.loads(p.read_text()) for p in (plain, hinted))
    assert b["pad_hint"] == [3.0, -4.0, 40.0, 0.2] and b["hint_rejected"] >= 0
    for band in (*BANDS, "all"):
        x, y = a["sitl_frames"]["day"][band], b["sitl_frames"]["day"][band]
        assert y["false_per_frame"] <= x["false_per_frame"]
        assert y["false_on_distractor_per_frame"] == 0.0
        assert y["recall"] == x["recall"] or (np.isnan(x["recall"]) and np.isnan(y["recall"]))


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--companion-view", "--pad-hint", "0"], "--pad-hint: got '0'"),
        (["--companion-view", "--pad-hint", "0,0,-5"], "--pad-hint: got '0,0,-5'"),
        (["--companion-view", "--pad-hint", "north,0"], "--pad-hint: got 'north,0'"),
        (["--companion-view", "--pad-hint", "0,0,10,-1"], "--pad-hint: got '0,0,10,-1'"),
        (["--pad-hint", "0,0"], "--pad-hint: got '0,0,15,0.2'.*with --companion-view"),
    ],
)
def test_a_malformed_or_misplaced_pad_hint_is_refused(extra, match):
    with pytest.raises(ValueError, match=match):
        main(["--model", "models/helipad.pt", "--sitl", "day", "--sitl-frames-per-band", "1", *extra])


def test_merging_the_boxes_of_one_pad_takes_away_only_false_detections_on_it():
    """Low over the pad the detector boxes its marking inside it and the pad with its pavement beside the
    pad itself: the companion's merge makes them one box, so the on-pad false detections go and the pad
    is still found wherever it was found without merging (town layout 7, 20-40 m, the shipped model)."""
    from companion.perception.loading import load_detector
    from groundstation.perception.sitl_frames import companion_view, evaluate_on_sitl_frames

    det = load_detector("models/helipad.pt")
    views = {m: companion_view(det, merge=m) for m in (False, True)}
    r = {
        m: evaluate_on_sitl_frames(v, ["day"], 8, 0, ((20.0, 40.0),), world_seed=7, probe=False)["day"]["all"]
        for m, v in views.items()
    }
    assert views[False].merged == 0 and views[True].merged > 0
    assert r[True]["false_on_pad_per_frame"] < r[False]["false_on_pad_per_frame"]
    assert r[True]["false_per_frame"] < r[False]["false_per_frame"]
    assert r[True]["recall"] >= r[False]["recall"]


def test_the_hint_gate_that_grows_with_height_drops_the_terminal_roof_and_keeps_the_pad():
    """Low in the start box, with the pad mostly out of view, the detector boxes the vertiport terminal's
    roof beside the pad (30 m east of it): a fixed 40 m gate (the survey's error at the top of the approach)
    lets it through, the companion's gate (15 m + 0.2 m per metre of height) drops it; the pad is found
    as often (town layout 7, 20-40 m, the shipped model, merged as the companion merges)."""
    from companion.config import DetectorConfig as CompanionDetectorConfig
    from companion.perception.loading import load_detector
    from companion.perception.pad_hint import PadHint
    from groundstation.perception.sitl_frames import companion_view, evaluate_on_sitl_frames

    det = load_detector("models/helipad.pt")
    grown = PadHint.from_config(CompanionDetectorConfig.model_validate({"pad_hint_ne_m": [0.0, 0.0]}))
    views = {"fixed": companion_view(det, PadHint(0.0, 0.0, 40.0)), "grown": companion_view(det, grown)}
    r = {
        m: evaluate_on_sitl_frames(v, ["day"], 16, 0, ((20.0, 40.0),), world_seed=7, probe=False)["day"][
            "all"
        ]
        for m, v in views.items()
    }
    assert views["grown"].hint_rejected > views["fixed"].hint_rejected
    assert r["grown"]["false_per_frame"] < r["fixed"]["false_per_frame"]
    assert r["grown"]["recall"] == r["fixed"]["recall"] > 0.9


def test_no_merge_needs_the_companion_view():
    from msgs.cli import UsageError

    with pytest.raises(UsageError, match="--no-merge.*with --companion-view"):
        main(["--model", "models/helipad.pt", "--sitl", "day", "--sitl-frames-per-band", "1", "--no-merge"])
