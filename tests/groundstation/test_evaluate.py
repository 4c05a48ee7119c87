"""Metrics against hand-computed cases, and the evaluate command on a real checkpoint."""

import json

import numpy as np
import pytest

from groundstation.perception.metrics import coco_map, precision_recall

GT = [np.array([[100.0, 100.0, 200.0, 200.0]])]


def _shifted(dx: float) -> np.ndarray:
    return np.array([[100.0 + dx, 100.0, 200.0 + dx, 200.0]])


def test_perfect_detections_score_one():
    gts = [
        np.array([[10.0, 10.0, 50.0, 60.0]]),
        np.zeros((0, 4)),
        np.array([[0.0, 0.0, 30.0, 30.0], [60, 60, 90, 95]]),
    ]
    dets = [(g.copy(), np.full(len(g), 0.9)) for g in gts]
    assert coco_map(gts, dets) == pytest.approx((1.0, 1.0))
    assert precision_recall(gts, dets, 0.25) == (1.0, 1.0)


def test_map50_95_counts_the_iou_thresholds_a_box_passes():
    # shift 25 px of a 100 px box: IoU = 75*100 / (2*10000 - 7500) = 0.6 -> passes 0.50, 0.55, 0.60 of ten
    iou = 7500 / 12500
    assert iou == pytest.approx(0.6)
    map50, map50_95 = coco_map(GT, [(_shifted(25.0), np.array([0.8]))])
    assert map50 == pytest.approx(1.0)
    assert map50_95 == pytest.approx(0.3)


def test_false_positive_ranked_first_halves_ap_and_precision():
    far = np.array([[400.0, 400.0, 450.0, 450.0]])
    dets = [(np.concatenate([far, GT[0]]), np.array([0.9, 0.8]))]
    map50, _ = coco_map(GT, dets)
    assert map50 == pytest.approx(0.5)  # precision 0.5 at recall 1, interpolated over all recall points
    assert precision_recall(GT, dets, 0.25) == pytest.approx((0.5, 1.0))
    # the threshold removes the lower-scored true positive: nothing found, one false claim
    assert precision_recall(GT, dets, 0.85) == pytest.approx((0.0, 0.0))


def test_missed_box_and_no_detections():
    gts = [GT[0], np.array([[0.0, 0.0, 40.0, 40.0]])]
    dets = [(GT[0].copy(), np.array([0.7])), (np.zeros((0, 4)), np.zeros(0))]
    map50, _ = coco_map(gts, dets)
    assert map50 == pytest.approx(0.5, abs=0.01)  # recall tops out at 0.5 with precision 1
    assert precision_recall(gts, dets, 0.25) == pytest.approx((1.0, 0.5))
    assert coco_map(gts, [(np.zeros((0, 4)), np.zeros(0))] * 2) == (0.0, 0.0)
    with pytest.raises(ValueError, match="ground-truth images"):
        coco_map(gts, dets[:1])


def test_evaluate_command_on_shipped_model(tmp_path):
    from groundstation.dataset.synth import generate_dataset
    from groundstation.perception.evaluate_cli import main

    generate_dataset(tmp_path / "ds", 10, seed=3, progress=False)
    report = tmp_path / "eval.json"
    assert (
        main(["--model", "models/helipad.pt", "--data", str(tmp_path / "ds"), "--report", str(report)]) == 0
    )
    r = json.loads(report.read_text())
    assert r["n_images"] == 2 and set(r) >= {"map50", "map50_95", "precision", "recall"}
    assert all(0.0 <= r[k] <= 1.0 for k in ("map50", "map50_95", "precision", "recall"))
