"""Training: the two BO knobs' semantics, bit-identical reproducibility, and that a short run learns."""

import json

import numpy as np
import pytest

from companion.perception import DetectorConfig, load_detector
from groundstation.dataset.synth import generate_dataset
from groundstation.perception.augment import (
    apply_value_gain,
    augment,
    random_brightness,
    random_scale_translate,
    sample_rng,
)
from groundstation.perception.data import load_split
from groundstation.perception.train import TrainConfig, train

TINY = DetectorConfig(input_size_px=96)


def _image(seed=0, size=96):
    return np.random.default_rng(seed).integers(0, 256, (size, size, 3), dtype=np.uint8)


def test_scale_zero_and_brightness_zero_are_the_identity():
    img = _image()
    boxes = np.array([[10.0, 20.0, 50.0, 60.0]])
    out, out_boxes = random_scale_translate(img, boxes, 0.0, sample_rng(0, 0, 0), translate=0.0)
    assert np.array_equal(out, img) and np.array_equal(out_boxes, boxes)
    assert np.array_equal(random_brightness(img, 0.0, sample_rng(0, 0, 1)), img)


def test_scale_gain_zooms_boxes_about_the_centre_within_its_range():
    img = _image()
    box = np.array([[38.0, 38.0, 58.0, 58.0]])  # 20 px, centred
    sides = []
    for i in range(200):
        _, b = random_scale_translate(img, box, 0.5, sample_rng(1, 0, i), translate=0.0)
        sides.append(b[0, 2] - b[0, 0])
        assert b[0, 0] + b[0, 2] == pytest.approx(96.0)  # still centred: zoom about the image centre
    assert 10.0 <= min(sides) < 11.5 and 28.5 < max(sides) <= 30.0  # gain spans [0.5, 1.5]


def test_brightness_scales_hsv_value_and_keeps_hue_and_saturation():
    import cv2

    img = np.clip(_image(2) // 2 + 20, 0, 255).astype(np.uint8)  # V <= 147: a 1.5 gain never clips
    brighter = apply_value_gain(img, 1.5)
    hsv0, hsv1 = (
        cv2.cvtColor(img, cv2.COLOR_BGR2HSV).astype(int),
        cv2.cvtColor(brighter, cv2.COLOR_BGR2HSV).astype(int),
    )
    np.testing.assert_allclose(hsv1[..., 2], hsv0[..., 2] * 1.5, atol=1.0)
    assert np.abs(hsv1[..., 1] - hsv0[..., 1]).max() <= 8  # 8-bit rounding of R, G, B only
    gains = [
        float(random_brightness(np.full((4, 4, 3), 100, np.uint8), 0.3, sample_rng(3, 0, i)).mean()) / 100
        for i in range(200)
    ]
    assert 0.69 <= min(gains) < 0.75 and 1.25 < max(gains) <= 1.31
    with pytest.raises(ValueError, match="brightness"):
        augment(img, np.zeros((0, 4)), 0.5, 1.5, sample_rng(0, 0, 0))


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny")
    generate_dataset(root, 15, seed=4, progress=False)
    return load_split(root, "train", 96), load_split(root, "val", 96)


def _short(tiny_data, seed, scale=0.5, sensor=None):
    tcfg = TrainConfig(epochs=2, batch_size=4, eval_every_epochs=2)
    res = train(
        *tiny_data,
        scale=scale,
        brightness=0.4,
        seed=seed,
        tcfg=tcfg,
        dcfg=TINY,
        progress=False,
        sensor=sensor,
    )
    from companion.perception import weights_sha256

    return weights_sha256(res.model.state_dict())


def test_same_inputs_give_bit_identical_weights_and_other_seeds_do_not(tiny_data):
    a = _short(tiny_data, seed=1)
    assert a == _short(tiny_data, seed=1)
    assert a != _short(tiny_data, seed=2)
    assert a != _short(tiny_data, seed=1, scale=0.2)


def test_sensor_augmentation_at_its_defaults_leaves_training_bit_identical(tiny_data):
    from groundstation.perception.sensor_augment import SensorAugment

    a = _short(tiny_data, seed=1)
    assert a == _short(tiny_data, seed=1, sensor=SensorAugment())
    assert a != _short(tiny_data, seed=1, sensor=SensorAugment(low_light=0.8))


def test_short_training_learns_and_writes_report_curves_and_checkpoint(tmp_path):
    from groundstation.perception.train_cli import main

    generate_dataset(tmp_path / "ds", 200, seed=11, progress=False)
    report_path = tmp_path / "report.json"
    rc = main(
        [
            "--data",
            str(tmp_path / "ds"),
            "--scale",
            "0.3",
            "--brightness",
            "0.3",
            "--seed",
            "0",
            "--epochs",
            "8",
            "--batch-size",
            "8",
            "--input-size",
            "128",
            "--out",
            str(tmp_path / "run"),
            "--report",
            str(report_path),
            "--no-progress",
        ]
    )
    assert rc == 0
    r = json.loads(report_path.read_text())
    assert r["map50"] >= 0.5, f"mAP50 {r['map50']:.3f} after a short training"
    assert len(r["weights_sha256"]) == 64 and (tmp_path / "run" / "model.curves.png").stat().st_size > 1000
    det = load_detector(r["checkpoint"])
    assert det.cfg.input_size_px == 128 and det.meta["weights_sha256"] == r["weights_sha256"]
    assert len(r["history"]) == 8 and r["history"][-1]["loss"] < r["history"][0]["loss"]
