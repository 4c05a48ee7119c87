"""The companion's detector API on the shipped model: finds pads, maps boxes to the input image, fuses ensembles."""

import json

import cv2
import numpy as np
import pytest
import torch

from companion.perception import Detection, EnsembleDetector, load_checkpoint, load_detector, save_checkpoint
from companion.perception.boxes import box_iou_np
from groundstation.dataset.synth import generate_tile

SHIPPED = "models/helipad.pt"
UNSEEN_SEED = 991  # tiles never used in training


@pytest.fixture(scope="module")
def detector():
    return load_detector(SHIPPED)


@pytest.fixture(scope="module")
def tiles():
    out = [generate_tile(UNSEEN_SEED, i) for i in range(16)]
    return [t for t in out if len(t[1]) == 1][:8], [t for t in out if len(t[1]) == 0]


def test_shipped_model_finds_unseen_pads(detector, tiles):
    positives, _ = tiles
    hits = 0
    for img, boxes, _ in positives:
        dets = detector.detect(img)
        assert all(isinstance(d, Detection) and d.box_std_px is None for d in dets)
        assert [d.confidence for d in dets] == sorted((d.confidence for d in dets), reverse=True)
        if dets and box_iou_np(np.array(dets[0].box_xyxy_px), boxes)[0, 0] >= 0.5:
            hits += 1
    assert hits >= 0.75 * len(positives), f"top detection hit only {hits}/{len(positives)} pads"


def test_boxes_are_in_the_input_images_pixels(detector, tiles):
    img, boxes, _ = tiles[0][0]
    small = cv2.resize(img, (448, 448), interpolation=cv2.INTER_AREA)
    d640, d448 = detector.detect(img)[0], detector.detect(small)[0]
    np.testing.assert_allclose(np.array(d448.box_xyxy_px) / 448, np.array(d640.box_xyxy_px) / 640, atol=0.01)
    assert all(0 <= v <= 448 for v in d448.box_xyxy_px)


def test_bad_inputs_are_named(detector, tmp_path):
    with pytest.raises(ValueError, match="uint8 HxWx3"):
        detector.detect(np.zeros((64, 64), np.uint8))
    with pytest.raises(ValueError, match="uint8 HxWx3"):
        detector.detect(np.zeros((64, 64, 3), np.float32))
    with pytest.raises(FileNotFoundError, match="not found"):
        load_detector(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="junk.pt"):
        load_detector(tmp_path / "junk.pt")
    with pytest.raises(ValueError, match="input_size_px"):
        load_detector(SHIPPED, {"input_size_px": 128})
    strict = load_detector(SHIPPED, {"conf_threshold": 0.999999})
    assert strict.detect(np.full((448, 448, 3), 128, np.uint8)) == []


def test_ensemble_of_identical_members_has_zero_spread_and_perturbed_members_do_not(
    tmp_path, detector, tiles
):
    img = tiles[0][0][0]
    model, cfg, _ = load_checkpoint(SHIPPED)
    same = tmp_path / "same"
    for j in range(3):
        save_checkpoint(same / f"member_{j}.pt", model, cfg)
    (same / "ensemble.json").write_text(json.dumps({"members": [f"member_{j}.pt" for j in range(3)]}))
    ens = load_detector(same)
    assert isinstance(ens, EnsembleDetector)
    d_ens, d_one = ens.detect(img)[0], detector.detect(img)[0]
    assert d_ens.box_std_px == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(d_ens.box_xyxy_px, d_one.box_xyxy_px, atol=1e-4)
    assert d_ens.confidence == pytest.approx(d_one.confidence, abs=1e-5)

    varied = tmp_path / "varied"
    gen = torch.Generator().manual_seed(0)
    for j in range(3):
        m, c, _ = load_checkpoint(SHIPPED)
        with torch.no_grad():
            for head in m.heads:  # nudge the box regression so the members disagree a little
                head[-1].weight[1:] += 0.02 * (j + 1) * torch.randn(head[-1].weight[1:].shape, generator=gen)
        save_checkpoint(varied / f"member_{j}.pt", m, c)
    (varied / "ensemble.json").write_text(json.dumps({"members": [f"member_{j}.pt" for j in range(3)]}))
    d_var = load_detector(varied).detect(img)[0]
    assert d_var.box_std_px is not None and d_var.box_std_px > 0.1


def test_onnx_export_matches_torch(tmp_path, detector, tiles):
    from companion.perception.onnx_runtime import OnnxDetector, export_onnx

    onnx_det = load_detector(export_onnx(SHIPPED, tmp_path / "helipad.onnx"))
    assert isinstance(onnx_det, OnnxDetector) and onnx_det.cfg == detector.cfg
    for img, _, _ in tiles[0][:3] + tiles[1][:1]:
        a, b = detector.detect(img), onnx_det.detect(img)
        assert len(a) == len(b)
        for da, db in zip(a, b, strict=True):
            np.testing.assert_allclose(da.box_xyxy_px, db.box_xyxy_px, atol=1e-2)
            assert da.confidence == pytest.approx(db.confidence, abs=1e-4)


def test_low_light_lift_brightens_dark_frames_only(detector, tiles):
    day = tiles[0][0][0]  # a daylight tile with a pad
    assert detector.low_light(day) is day  # bright frames pass untouched
    dark = (day.astype(np.float32) * 0.15).astype(np.uint8)
    lifted = detector.low_light(dark)
    assert abs(lifted.max(axis=2).mean() / 255.0 - detector.cfg.low_light_target) < 0.12
    assert detector.with_config(low_light_below=0.0).low_light(dark) is dark  # 0 turns it off
    with pytest.raises(ValueError, match="low_light_below"):
        detector.with_config(low_light_below=0.5, low_light_target=0.4)


def test_low_light_lift_lets_the_day_model_find_the_pad_at_night(detector):
    """SITL night frames over the pad: found with the lift, missed without (the shipped day model)."""
    from sitl.camera import Camera, euler_to_quat

    cam = Camera.from_config(condition="night", seed=0)
    found = {"lift": 0, "off": 0}
    for pos in ([5.0, -3.0, -30.0], [2.0, 2.0, -40.0], [0.0, 0.0, -50.0], [3.0, -2.0, -35.0]):
        frame = cam.render(np.array(pos), euler_to_quat(0.0, 0.0, 0.3), np.zeros(3), np.zeros(3), 0.0)
        for name, d in (("lift", detector), ("off", detector.with_config(low_light_below=0.0))):
            ious = [
                box_iou_np(np.array(x.box_xyxy_px), np.array(frame.pad_box_px))[0, 0]
                for x in d.detect(frame.image_bgr)
            ]
            found[name] += max(ious, default=0.0) >= 0.4
    assert found["off"] == 0 and found["lift"] >= 3, found


def test_onnx_runtime_of_a_checkpoint_is_exported_once_and_matches_torch(
    tmp_path, monkeypatch, detector, tiles
):
    """``runtime="onnx"`` on a .pt: exported into the cache under the file's sha256 (once: a second load
    reuses the file), run by onnxruntime with the companion's thread count, same detections as torch."""
    from companion.perception.onnx_runtime import OnnxDetector

    monkeypatch.setenv("VTOL_CACHE_DIR", str(tmp_path))
    det = load_detector(SHIPPED, {"num_threads": 1, "conf_threshold": 0.2}, runtime="onnx")
    assert isinstance(det, OnnxDetector) and det.cfg.conf_threshold == 0.2
    (cached,) = (tmp_path / "onnx").glob("*.onnx")
    mtime = cached.stat().st_mtime_ns
    load_detector(SHIPPED, runtime="onnx")
    assert cached.stat().st_mtime_ns == mtime and len(list((tmp_path / "onnx").iterdir())) == 1
    ref = detector.with_config(conf_threshold=0.2)
    for img, _, _ in tiles[0][:3] + tiles[1][:1]:
        a, b = ref.detect(img), det.detect(img)
        assert len(a) == len(b)
        for da, db in zip(a, b, strict=True):
            np.testing.assert_allclose(da.box_xyxy_px, db.box_xyxy_px, atol=1e-2)
            assert da.confidence == pytest.approx(db.confidence, abs=1e-4)
    with pytest.raises(ValueError, match="runtime"):
        load_detector(SHIPPED, runtime="tensorrt")
