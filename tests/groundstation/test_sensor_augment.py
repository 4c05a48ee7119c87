"""Sensor-effect augmentations: off by default and then no change at all, seeded, each doing what it says."""

import numpy as np
import pytest

from companion.perception.detector import low_light_lift
from companion.perception.integrate import INTEGRATE_WHITE
from groundstation.dataset.synth import generate_tile
from groundstation.perception.sensor_augment import (
    EFFECTS,
    NIGHT_ONLY,
    SensorAugment,
    apply_sensor,
    pad_light_layer,
)

LIFT = (0.25, 0.45)


@pytest.fixture(scope="module")
def tile():
    import cv2

    img, boxes, _ = generate_tile(0, 1)
    return cv2.resize(img, (192, 192), interpolation=cv2.INTER_AREA), boxes * 0.3


def _first_applied(img, aug, boxes, index=0):
    """The augmented image of the first epoch in which the effect is drawn (each is drawn half the time)."""
    for epoch in range(20):
        out = apply_sensor(img, aug, 3, epoch, index, *LIFT, boxes)
        if not np.array_equal(out, img):
            return out
    raise AssertionError("the effect was never applied in 20 epochs")


def test_default_strengths_change_nothing(tile):
    img, boxes = tile
    aug = SensorAugment()
    assert not aug.active
    for epoch in range(5):
        assert np.array_equal(apply_sensor(img, aug, 0, epoch, 0, *LIFT, boxes), img)


def test_strengths_outside_0_1_are_refused():
    with pytest.raises(ValueError, match="rain"):
        SensorAugment(rain=1.5)


def test_effects_are_seeded_per_sample_and_independent_of_each_other(tile):
    img, boxes = tile
    a = apply_sensor(img, SensorAugment(noise=0.5, blur=0.5), 1, 2, 3, *LIFT, boxes)
    assert np.array_equal(a, apply_sensor(img, SensorAugment(noise=0.5, blur=0.5), 1, 2, 3, *LIFT, boxes))
    outs = [apply_sensor(img, SensorAugment(noise=0.5), 1, e, 3, *LIFT, boxes) for e in range(8)]
    assert any(not np.array_equal(outs[0], o) for o in outs[1:])


def test_each_effect_changes_the_image_and_keeps_uint8(tile):
    img, boxes = tile
    for name in EFFECTS:
        if name in NIGHT_ONLY:
            continue  # see test_pad_lights_are_drawn_at_night_only_around_the_pads
        out = _first_applied(img, SensorAugment(**{name: 1.0}), boxes)
        assert out.shape == img.shape and out.dtype == np.uint8, name


def test_haze_lowers_contrast_and_blur_removes_detail(tile):
    img, boxes = tile
    hazy = _first_applied(img, SensorAugment(haze=1.0), boxes)
    assert hazy.astype(float).std() < img.astype(float).std()
    soft = _first_applied(img, SensorAugment(blur=1.0), boxes)
    grad = lambda a: np.abs(np.diff(a.astype(float), axis=1)).mean()  # noqa: E731
    assert grad(soft) < grad(img)


def test_low_light_ends_with_the_detectors_tone_curve(tile):
    img, boxes = tile
    outs = [apply_sensor(img, SensorAugment(low_light=1.0), 0, e, 0, *LIFT, boxes) for e in range(20)]
    night = [o for o in outs if not np.array_equal(o, img)]
    assert night
    means = [o.max(axis=2).mean() / 255 for o in night]
    # a dark frame is lifted by the tone curve to about its target: nothing stays darker than its threshold
    assert min(means) >= LIFT[0] - 0.03
    assert any(abs(m - LIFT[1]) < 0.1 for m in means)
    assert all(np.array_equal(low_light_lift(o, *LIFT), o) for o in night)


def _both_drawn(names, seed=3, index=0):
    from groundstation.perception.sensor_augment import APPLY_PROB, effect_rng

    for epoch in range(50):
        if all(effect_rng(seed, epoch, index, n).random() < APPLY_PROB for n in names):
            return epoch
    raise AssertionError(f"{names} never drawn together in 50 epochs")


@pytest.mark.parametrize("weather", ["rain", "haze"])
def test_rain_and_fog_at_night_fall_in_the_dark_scene_before_the_tone_curve(tile, weather):
    img, boxes = tile
    epoch = _both_drawn((weather, "low_light"))
    dry = apply_sensor(img, SensorAugment(low_light=1.0), 3, epoch, 0, *LIFT, boxes)
    wet = apply_sensor(img, SensorAugment(low_light=1.0, **{weather: 1.0}), 3, epoch, 0, *LIFT, boxes)
    assert wet.shape == img.shape and wet.dtype == np.uint8
    assert not np.array_equal(wet, dry)
    # still what the companion would see: the tone curve is the last step (lifting again changes nothing)
    assert np.array_equal(low_light_lift(wet, *LIFT), wet)


def test_night_rain_is_applied_to_the_dark_linear_image_and_its_streaks_are_lit():
    from groundstation.perception.sensor_augment import low_light, rain_linear

    seen = []

    def wet(f):
        seen.append(float(f.max(axis=2).mean()) / 255)
        return f

    img = np.full((192, 192, 3), 120, np.uint8)
    low_light(img, 1.0, np.random.default_rng(0), *LIFT, None, wet)
    assert len(seen) == 1 and seen[0] < LIFT[0]  # dark, before the tone curve lifts it
    dark = np.full((192, 192, 3), 10.0, np.float32)
    lit = [rain_linear(dark, 1.0, np.random.default_rng(k), night=True) for k in range(5)]
    # lamp-lit drops stand out of a dark scene: streak pixels well above its level, many of them
    assert max(float((w > 20.0).mean()) for w in lit) > 0.03


def test_rain_streaks_are_many_and_mostly_radial_from_near_the_centre():
    from groundstation.perception.sensor_augment import streak_layer

    radial = 0
    for k in range(10):
        layer = streak_layer(192, 1.0, np.random.default_rng(k))
        assert layer.dtype == np.float32 and layer.shape == (192, 192)
        assert (layer > 0.05).mean() > 0.02  # a dense curtain, not a few lines
        # a radial field leaves the centre's neighbourhood darker than the rim (short streaks there)
        c = layer[80:112, 80:112].mean()
        rim = np.concatenate([layer[:32].ravel(), layer[-32:].ravel()]).mean()
        radial += c < rim
    assert radial >= 5


def test_pad_lights_are_drawn_at_night_only_around_the_pads(tile):
    img, boxes = tile
    for epoch in range(10):  # by day there is nothing to light
        assert np.array_equal(
            apply_sensor(img, SensorAugment(pad_lights=1.0), 3, epoch, 0, *LIFT, boxes), img
        )
    epoch = _both_drawn(("low_light", "pad_lights"))
    dark = apply_sensor(img, SensorAugment(low_light=1.0), 3, epoch, 0, *LIFT, boxes)
    lit = apply_sensor(img, SensorAugment(low_light=1.0, pad_lights=1.0), 3, epoch, 0, *LIFT, boxes)
    assert lit.dtype == np.uint8 and not np.array_equal(lit, dark)
    assert np.array_equal(low_light_lift(lit, *LIFT), lit)

    rng = np.random.default_rng(0)
    box = np.array([[60.0, 70.0, 100.0, 110.0]])
    layer = pad_light_layer(192, 1.0, rng, box).max(axis=2)
    ys, xs = np.nonzero(layer > 0)
    assert len(xs) >= 12  # a ring of lights, not one lamp
    cx, cy = xs.mean(), ys.mean()
    assert abs(cx - 80) < 6 and abs(cy - 90) < 6  # centred on the pad
    r = np.maximum(np.abs(xs - 80), np.abs(ys - 90))
    assert r.min() >= 6 and r.max() <= 20 * 1.6 + 4  # on its edge (or the floodlights just outside)
    assert not pad_light_layer(192, 0.0, np.random.default_rng(0), box).any()  # strength 0: no pad lit


def test_the_stretch_is_drawn_at_night_only_and_moves_the_dark_frame_toward_the_integration_s_levels(tile):
    img, boxes = tile
    for epoch in range(10):  # by day there is no dark frame to stretch
        assert np.array_equal(apply_sensor(img, SensorAugment(stretch=1.0), 3, epoch, 0, *LIFT, boxes), img)
    epoch = _both_drawn(("low_light", "stretch"))
    # no tone curve (lift_below 0), to see the levels the stretch leaves
    plain = apply_sensor(img, SensorAugment(low_light=1.0), 3, epoch, 0, 0.0, 0.45, boxes).max(axis=2)
    wide = apply_sensor(img, SensorAugment(low_light=1.0, stretch=1.0), 3, epoch, 0, 0.0, 0.45, boxes).max(
        axis=2
    )
    white = 255 * INTEGRATE_WHITE
    assert np.percentile(wide, 1) <= np.percentile(plain, 1)
    assert abs(np.percentile(wide, 99) - white) < abs(np.percentile(plain, 99) - white)
