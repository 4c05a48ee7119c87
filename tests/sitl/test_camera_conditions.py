"""Conditions differ measurably, the sensor behaves like one, and frames are reproducible from the seed.

Stated amounts (60 m above ground, pad in view, level attitude, the shipped presets): night mean
brightness < 25% of day's; fog keeps < 30% and rain < 60% of day's RMS contrast; night sensor noise is
> 2x day's (auto-exposure runs out of exposure time and turns up the gain).
"""

from __future__ import annotations

import numpy as np
import pytest

from msgs.camera import CameraHeader
from msgs.config import ConfigError
from sitl.camera import Camera, Condition, euler_to_quat, load_condition

POSE = ([5.0, -3.0, -60.0], euler_to_quat(0.0, 0.0, 0.3))
STILL = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def cam() -> Camera:
    """The shipped town and presets; texture at 5 cm (not 2.5 cm) near the pad to keep relighting quick."""
    coarser = {"texture.base_texel_m": 0.05, "texture.level_size_px": 1024}
    return Camera.from_config(condition="day", seed=0, world_overrides=coarser)


def _frame(cam: Camera, condition: str, seed: int = 0, pose=POSE, motion=STILL, t_s: float = 1.0):
    cam.set_condition(condition, seed)
    return cam.render(pose[0], pose[1], motion[0], motion[1], t_s)


def _gray(frame) -> np.ndarray:
    return frame.image_bgr.astype(np.float32).mean(axis=2)


def _rms_contrast(frame) -> float:
    g = _gray(frame)
    return float(g.std() / g.mean())


def _noise_dn(cam: Camera, condition: str) -> float:
    """Sensor noise: the spread of the difference of two seeds at the same pose and time, per frame."""
    a, b = _gray(_frame(cam, condition, 1)), _gray(_frame(cam, condition, 2))
    return float((a - b).std() / np.sqrt(2))


def test_every_shipped_condition_loads():
    for c in Condition:
        assert load_condition(c).description


def test_unknown_condition_names_the_available_ones(cam):
    with pytest.raises(ConfigError, match="available.*night_rain"):
        cam.set_condition("moonlight", 0)


def test_night_is_dark_and_noisy(cam):
    day, night = _frame(cam, "day"), _frame(cam, "night")
    assert _gray(night).mean() < 0.25 * _gray(day).mean()
    assert night.gain == cam.cfg.sensor.gain_max and night.exposure_s == cam.cfg.sensor.exposure_max_s
    assert day.gain == 1.0
    assert _noise_dn(cam, "night") > 2.0 * _noise_dn(cam, "day")


def test_fog_and_rain_reduce_contrast(cam):
    day = _rms_contrast(_frame(cam, "day"))
    assert _rms_contrast(_frame(cam, "fog")) < 0.30 * day
    assert _rms_contrast(_frame(cam, "rain")) < 0.60 * day


def test_fog_fades_with_distance(cam):
    """Higher up, the ground is farther: fog removes more of its contrast than at low altitude."""
    low = _rms_contrast(_frame(cam, "fog", pose=([5.0, -3.0, -20.0], POSE[1])))
    high = _rms_contrast(_frame(cam, "fog", pose=([5.0, -3.0, -120.0], POSE[1])))
    day_low = _rms_contrast(_frame(cam, "day", pose=([5.0, -3.0, -20.0], POSE[1])))
    day_high = _rms_contrast(_frame(cam, "day", pose=([5.0, -3.0, -120.0], POSE[1])))
    assert high / day_high < 0.5 * (low / day_low)


def test_same_seed_same_frame_other_seed_other_noise(cam):
    a = _frame(cam, "night_rain", 3).image_bgr
    b = _frame(cam, "night_rain", 3).image_bgr
    assert np.array_equal(a, b)
    other = Camera(cam.cfg, cam.world, "night_rain", 3)
    assert np.array_equal(a, other.render(POSE[0], POSE[1], *STILL, 1.0).image_bgr)
    assert not np.array_equal(a, _frame(cam, "night_rain", 4).image_bgr)


def test_pitch_rate_blurs_along_the_image_vertical(cam):
    """At dusk the exposure is ~20 ms: a 1 rad/s pitch rate smears ~4 px along image y (body x)."""
    pose = ([5.0, -3.0, -20.0], euler_to_quat(0.0, 0.0, 0.0))
    still = _gray(_frame(cam, "dusk", pose=pose))
    moving = _gray(_frame(cam, "dusk", pose=pose, motion=([0.0, 0.0, 0.0], [0.0, 1.0, 0.0])))
    gy = lambda g: float(np.mean(np.diff(g, axis=0) ** 2))  # noqa: E731
    gx = lambda g: float(np.mean(np.diff(g, axis=1) ** 2))  # noqa: E731
    kept_y, kept_x = gy(moving) / gy(still), gx(moving) / gx(still)
    assert kept_y < 0.6 and kept_x > kept_y + 0.25, (kept_y, kept_x)


def test_encode_gives_a_decodable_jpeg_and_a_valid_header(cam):
    import cv2

    frame = _frame(cam, "day")
    payload, hdr = cam.encode(frame, 7, 1_500_000)
    assert CameraHeader.decode(hdr.encode()) == hdr
    assert (hdr.seq, hdr.stamp_us, hdr.width, hdr.height, hdr.encoding) == (7, 1_500_000, 448, 448, "jpeg")
    img = cv2.imdecode(np.frombuffer(payload, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (448, 448, 3)
    assert float(np.abs(img.astype(np.float32) - frame.image_bgr).mean()) < 4.0


def test_rendering_from_worker_threads_matches_sequential(cam):
    """The SITL renders in a worker thread: concurrent renders give the frames a single thread gives."""
    from concurrent.futures import ThreadPoolExecutor

    cam.set_condition("night", 5)
    times = [0.1 * i for i in range(6)]
    sequential = [cam.render(POSE[0], POSE[1], *STILL, t).image_bgr for t in times]
    with ThreadPoolExecutor(max_workers=3) as pool:
        threaded = list(pool.map(lambda t: cam.render(POSE[0], POSE[1], *STILL, t).image_bgr, times))
    assert all(np.array_equal(a, b) for a, b in zip(sequential, threaded, strict=True))
    assert not np.array_equal(sequential[0], sequential[1])  # noise follows the frame time


def test_night_lamps_bloom(cam, tmp_path):
    """Lamps saturate the sensor at night and their glare spreads over many pixels (off: only a few)."""
    import yaml

    from sitl.camera.config import CONDITIONS_DIR

    night = yaml.safe_load((CONDITIONS_DIR / "night.yaml").read_text())
    (tmp_path / "night.yaml").write_text(yaml.safe_dump(night))
    (tmp_path / "night_no_glare.yaml").write_text(yaml.safe_dump({**night, "bloom_strength": 0.0}))
    other = Camera(cam.cfg, cam.world, "night", 0, conditions_dir=tmp_path)
    pose = ([3.0, -2.0, -20.0], euler_to_quat(0.0, 0.0, 0.2))
    bright = lambda f: int((f.image_bgr.max(axis=2) > 200).sum())  # noqa: E731
    with_glare = bright(other.render(pose[0], pose[1], *STILL, 1.0))
    other.set_condition("night_no_glare", 0)
    without = bright(other.render(pose[0], pose[1], *STILL, 1.0))
    n_lights = cam.world.cfg.pad.perimeter_lights
    assert with_glare > 3 * max(without, 1) and with_glare > 10 * n_lights, (with_glare, without)
