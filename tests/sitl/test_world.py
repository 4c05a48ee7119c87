"""The world: deterministic from its seed, a distractor far enough away, levels that agree, lamps that light."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sitl.world import Illumination, get_world, light_world, load_world_config
from sitl.world.layout import build_scene

SMALL = {"texture.base_texel_m": 0.05, "texture.level_size_px": 1024}  # same as the condition tests: cached


@pytest.fixture(scope="module")
def world():
    return get_world(load_world_config(overrides=SMALL))


def test_same_seed_same_town_other_seed_other_town():
    cfg = load_world_config(overrides={"extent_m": 150.0})
    a, b = build_scene(cfg), build_scene(cfg)
    assert len(a.shapes) == len(b.shapes) and all(
        np.array_equal(p.pts_ne_m, q.pts_ne_m) for p, q in zip(a.shapes, b.shapes, strict=True)
    )
    c = build_scene(load_world_config(overrides={"seed": cfg.seed + 1, "extent_m": 150.0}))
    assert len(c.shapes) != len(a.shapes) or not all(
        np.array_equal(p.pts_ne_m, q.pts_ne_m) for p, q in zip(a.shapes, c.shapes, strict=True)
    )


def test_distractor_pad_is_at_least_60_m_from_the_target():
    cfg = load_world_config()
    d = np.hypot(cfg.distractor.north_m - cfg.pad.north_m, cfg.distractor.east_m - cfg.pad.east_m)
    assert cfg.distractor.enabled and d >= 60.0


def test_pyramid_levels_show_the_same_ground(world):
    """Level k+1 is level k at half resolution (same place, same colours), up to texture grain."""
    for k in range(len(world.levels) - 1):
        fine, coarse = world.levels[k].albedo, world.levels[k + 1].albedo
        n = fine.shape[0]
        down = cv2.resize(fine, (n // 2, n // 2), interpolation=cv2.INTER_AREA).astype(np.float32)
        q = n // 4
        centre = coarse[q : q + n // 2, q : q + n // 2].astype(np.float32)
        down = cv2.GaussianBlur(down, (0, 0), 2.0)
        centre = cv2.GaussianBlur(centre, (0, 0), 2.0)
        assert float(np.abs(down - centre).mean()) < 4.0, k


def test_lamps_light_the_pad_at_night_and_sun_shadows_darken_by_day(world):
    night = light_world(world, Illumination(0.0, (1, 1, 1), 1e-5, (1, 1, 1), 1.0, 0.0, 1.0))
    lv = night.levels[-1]
    rad = (lv.astype(np.float32) / 255.0) ** 2 / night.scale
    px = world.levels[-1].frame.to_px(np.array([[world.cfg.pad.north_m + 14.0, world.cfg.pad.east_m]]))[0]
    far = world.levels[-1].frame.to_px(
        np.array([[world.cfg.pad.north_m + 150.0, world.cfg.pad.east_m + 150.0]])
    )[0]
    on_apron = rad[int(px[1]), int(px[0])].mean()
    assert on_apron > 20 * np.median(rad)  # floodlit apron vs the town's typical ground
    assert on_apron > 20 * rad[int(far[1]) - 5 : int(far[1]) + 5, int(far[0]) - 5 : int(far[0]) + 5].mean()
    day = light_world(world, Illumination(1.0, (1, 1, 1), 0.25, (1, 1, 1), 0.0, 0.0, 1.0))
    lv0, sh = day.levels[-1], world.levels[-1].shadow
    albedo = world.levels[-1].albedo.astype(np.float32).mean(axis=2)
    rad = ((lv0.astype(np.float32) / 255.0) ** 2 / day.scale).mean(axis=2)
    ratio_shadow = np.median(rad[sh == 255] / np.maximum(albedo[sh == 255] / 255.0, 1e-3))
    ratio_sun = np.median(rad[sh == 0] / np.maximum(albedo[sh == 0] / 255.0, 1e-3))
    assert ratio_shadow == pytest.approx(0.25, rel=0.1) and ratio_sun == pytest.approx(1.25, rel=0.1)


def test_disk_cache_round_trips_the_world(tmp_path):
    from sitl.world.pyramid import World, cache_path, load_world, save_world

    cfg = load_world_config(
        overrides={"surroundings": False, "texture.level_size_px": 512, "texture.levels": 3}
    )
    built = World.build(cfg)
    path = cache_path(cfg, tmp_path)
    save_world(built, path)
    loaded = load_world(cfg, path)
    for a, b in zip(built.levels, loaded.levels, strict=True):
        assert a.frame == b.frame
        assert np.array_equal(a.albedo, b.albedo) and np.array_equal(a.shadow, b.shadow)
        assert np.array_equal(a.emissive, b.emissive)
    assert np.array_equal(built.lights.pos_ned_m, loaded.lights.pos_ned_m)
    assert np.array_equal(built.lights.glare, loaded.lights.glare)
    assert cache_path(load_world_config(overrides={"seed": 8}), tmp_path) != cache_path(
        load_world_config(), tmp_path
    )
