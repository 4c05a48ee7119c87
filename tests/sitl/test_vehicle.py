"""Physics checks of the GUAM Lift+Cruise model: trim, ground contact, batching, determinism, gradients, config."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from msgs.config import ConfigError
from sitl.vehicle import Reference, VehicleSim, advance
from sitl.vehicle.params import LIFT_ROTOR_DIAMETER_M, MASS_KG

CHUNK = 200  # one compiled scan length shared by the tests (1 s of sim time)


@pytest.fixture(scope="module")
def sim() -> VehicleSim:
    return VehicleSim()


def run(sim, state, ref, seconds):
    for _ in range(round(seconds / (CHUNK * sim.dt_s))):
        state = sim.advance(state, ref, CHUNK)
    return state


def test_hover_trim_near_guam_and_thrust_equals_weight(sim):
    rotor = sim.hover_rotor_speed_rad_s
    assert np.all(np.abs(rotor[:8] - 98.2) < 3.0), rotor  # GUAM: ~98.2 rad/s
    assert rotor[8] == pytest.approx(0.0, abs=1e-6)  # pusher off at hover
    obs = sim.observe(sim.hover_state([0.0, 0.0, -10.0], 0.0))  # the trim height
    # Accelerometer at trimmed hover reads -g along body z (thrust = weight), nothing else.
    np.testing.assert_allclose(obs.specific_force_body_m_s2, [0.0, 0.0, -9.80665], atol=2e-3)
    # Momentum-theory sanity: rotor thrust at that speed holds the mass within the cant losses.
    n = rotor[0] / (2 * np.pi)
    assert 8 * 0.12385 * 1.225 * n**2 * LIFT_ROTOR_DIAMETER_M**4 == pytest.approx(MASS_KG * 9.80665, rel=0.03)


def test_hover_holds_30_s_without_position_loop(sim):
    start = np.array([10.0, -5.0, -60.0])
    state = run(sim, sim.hover_state(start, 0.7), Reference.velocity([0.0, 0.0, 0.0], yaw=0.7), 30.0)
    obs = sim.observe(state)
    assert obs.step_index * sim.dt_s == pytest.approx(30.0)
    assert abs(obs.pos_ned_m[2] - start[2]) < 0.1
    assert np.hypot(*(obs.pos_ned_m[:2] - start[:2])) < 0.1
    assert abs(obs.euler_rad[2] - 0.7) < 0.01


def test_resting_on_ground_is_static_and_level(sim):
    state = sim.ground_state([3.0, 4.0, 0.0], 0.5)
    obs0 = sim.observe(state)
    obs = sim.observe(run(sim, state, Reference.off(), 3.0))
    assert obs.on_ground and obs0.on_ground
    assert -sim.config.gear.penetration_tolerance_m < obs.height_agl_m <= 0.0
    np.testing.assert_allclose(obs.pos_ned_m, obs0.pos_ned_m, atol=2e-3)
    assert np.linalg.norm(obs.vel_ned_m_s) < 1e-3
    assert np.max(np.abs(obs.euler_rad[:2])) < 1e-3
    np.testing.assert_allclose(obs.specific_force_body_m_s2, [0.0, 0.0, -9.80665], atol=5e-3)


def test_touchdown_at_1_m_s_comes_to_rest_without_bounce(sim):
    gear_h = sim.config.gear.height_m
    state = sim.hover_state([0.0, 0.0, -(gear_h + 4.0)], 0.0)
    ref = Reference.velocity([0.0, 0.0, 1.0], yaw=0.0)
    heights, contact_at, touch_vz = [], None, None
    for k in range(800):  # 5-step chunks: 20 s of sim time at 40 Hz resolution
        if contact_at is not None and k == contact_at + 200:
            ref = Reference.off()  # what the land detector does: disarm once down
        state = sim.advance(state, ref, 5)
        obs = sim.observe(state)
        heights.append(obs.height_agl_m)
        if obs.on_ground and contact_at is None:
            contact_at, touch_vz = k, obs.vel_ned_m_s[2]
    assert contact_at is not None, "never touched down"
    assert 0.5 < touch_vz < 1.2  # it really arrived at ~1 m/s
    heights = np.array(heights)
    assert heights.min() > -sim.config.gear.penetration_tolerance_m
    assert heights[contact_at:].max() < 0.2  # no bounce above 0.2 m
    assert obs.on_ground and np.linalg.norm(obs.vel_ned_m_s) < 0.01
    assert np.all(obs.rotor_speed_rad_s < 1.0)


def _batch_inputs(sim, n):
    rng = np.random.default_rng(7)
    starts = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(-40, 40, n), rng.uniform(-120, -20, n)])
    vels = rng.uniform(-1.0, 1.0, (n, 3))
    states = [sim.hover_state(s, float(y)) for s, y in zip(starts, rng.uniform(-3, 3, n), strict=True)]
    refs = [Reference.velocity(v, yaw=0.2) for v in vels]
    return states, refs


def _assert_same_states(a, b):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        assert x.shape == y.shape and x.dtype == y.dtype
        np.testing.assert_allclose(np.asarray(x, float), np.asarray(y, float), rtol=1e-5, atol=1e-4)


def test_vmap_over_64_vehicles_equals_single_runs(sim):
    states, refs = _batch_inputs(sim, 64)
    batched = jax.jit(jax.vmap(lambda s, r: advance(sim.model, s, r, CHUNK)))(
        sim.stack(states), sim.stack(refs)
    )
    singles = sim.stack([sim.advance(s, r, CHUNK) for s, r in zip(states, refs, strict=True)])
    _assert_same_states(batched, singles)
    assert float(jnp.std(batched.vehicle.pos_ned_m[:, 2])) > 1.0  # the 64 really differ
    # The fast batched path (batch-last layout) runs the same functions and agrees with both.
    _assert_same_states(sim.advance_batch(sim.stack(states), sim.stack(refs), CHUNK), singles)


def test_advance_batch_with_turbulence_and_one_shared_reference():
    turb = VehicleSim(overrides={"wind.turbulence_sigma_m_s": 1.5})
    states = [turb.hover_state([0.0, 0.0, -50.0 - i], 0.0, seed=i) for i in range(6)]
    ref = Reference.velocity([1.0, 0.0, 0.5], yaw=0.0)
    batched = turb.advance_batch(turb.stack(states), ref, 100)
    singles = turb.stack([turb.advance(s, ref, 100) for s in states])
    _assert_same_states(batched, singles)
    assert np.array_equal(np.asarray(batched.wind.key), np.asarray(singles.wind.key))  # the seeds' streams
    assert float(np.std(np.asarray(batched.wind_ned_m_s[:, 0]))) > 0.01  # six different gust histories


def test_advance_batch_refuses_unbatched_or_mismatched_inputs(sim):
    one = sim.hover_state([0.0, 0.0, -30.0], 0.0)
    ref = Reference.velocity([1.0, 0.0, 0.0], yaw=0.0)
    with pytest.raises(ValueError, match="leading batch axis"):
        sim.advance_batch(one, ref, 10)
    with pytest.raises(ValueError, match="3 states but references for"):
        sim.advance_batch(sim.stack([one] * 3), sim.stack([ref] * 2), 10)


_SPLIT_RUN = """
import json, sys
import jax, numpy as np
from sitl.vehicle import Reference, VehicleSim
sim = VehicleSim()
states = sim.stack([sim.hover_state([0.0, 0.0, -30.0 - i], 0.1 * i) for i in range(8)])
refs = sim.stack([Reference.velocity([0.5 * i - 2.0, 1.0, 0.2], yaw=0.0) for i in range(8)])
out = sim.advance_batch(states, refs, 50)
print(json.dumps({"devices": len(jax.devices()), "shards": len(out.vehicle.pos_ned_m.sharding.device_set),
                  "pos": np.asarray(out.vehicle.pos_ned_m).tolist()}))
"""


def test_advance_batch_splits_over_several_cpu_devices(tmp_path):
    """With two CPU devices the batch runs in two shards and gives the one-device numbers."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    results = []
    for flags in ("", "--xla_force_host_platform_device_count=2"):
        env = dict(os.environ, XLA_FLAGS=flags, PYTHONPATH=str(root))
        out = subprocess.run(
            [sys.executable, "-c", _SPLIT_RUN], env=env, capture_output=True, text=True, timeout=300
        )
        assert out.returncode == 0, out.stderr[-2000:]
        results.append(json.loads(out.stdout.strip().splitlines()[-1]))
    one, two = results
    assert (one["devices"], one["shards"]) == (1, 1) and (two["devices"], two["shards"]) == (2, 2)
    np.testing.assert_allclose(two["pos"], one["pos"], rtol=1e-5, atol=1e-4)


def test_runs_are_bit_for_bit_repeatable(sim):
    a = sim.advance(
        sim.hover_state([1.0, 2.0, -30.0], 0.1), Reference.velocity([1.0, -0.5, 0.3], yaw=0.4), CHUNK
    )
    b = sim.advance(
        sim.hover_state([1.0, 2.0, -30.0], 0.1), Reference.velocity([1.0, -0.5, 0.3], yaw=0.4), CHUNK
    )
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        assert np.array_equal(np.asarray(x), np.asarray(y))


def test_grad_of_final_altitude_wrt_command_is_finite_and_physical(sim):
    state = sim.hover_state([0.0, 0.0, -40.0], 0.0)

    def final_down(vz):
        ref = Reference.velocity(jnp.array([0.0, 0.0, 1.0]) * vz, yaw=0.0)
        return advance(sim.model, state, ref, CHUNK).vehicle.pos_ned_m[2]

    g = jax.jit(jax.grad(final_down))(jnp.float32(0.5))  # jitted: compiled once, persistent cache
    assert np.isfinite(float(g))
    assert 0.05 < float(g) < 1.0  # asking to sink faster ends lower, by less than 1 s x command


def test_seeded_turbulence_is_repeatable_and_seed_dependent():
    turb = VehicleSim(overrides={"wind.turbulence_sigma_m_s": 1.5})
    ref = Reference.hold([0.0, 0.0, -50.0], 0.0)
    a = run(turb, turb.hover_state([0.0, 0.0, -50.0], 0.0, seed=3), ref, 2.0)
    b = run(turb, turb.hover_state([0.0, 0.0, -50.0], 0.0, seed=3), ref, 2.0)
    c = run(turb, turb.hover_state([0.0, 0.0, -50.0], 0.0, seed=4), ref, 2.0)
    assert np.array_equal(np.asarray(a.wind_ned_m_s), np.asarray(b.wind_ned_m_s))
    assert np.array_equal(np.asarray(a.vehicle.pos_ned_m), np.asarray(b.vehicle.pos_ned_m))
    assert not np.array_equal(np.asarray(a.wind_ned_m_s), np.asarray(c.wind_ned_m_s))
    assert 0.05 < float(np.linalg.norm(np.asarray(a.wind_ned_m_s))) < 10.0


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"gear.stiffness_n_m": -5.0}, "gear.stiffness_n_m"),
        ({"wind.gusts": 1.0}, "wind.gusts"),
        ({"controller.schedule_speeds_m_s": [5.0, 0.0]}, "schedule_speeds_m_s"),
        ({"limits.horizontal_accel_max_m_s2": 5.0, "limits.tilt_max_rad": 0.1}, "horizontal_accel_max_m_s2"),
    ],
)
def test_bad_config_is_refused_naming_the_field(overrides, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        VehicleSim(overrides=overrides)


def test_bad_config_file_is_refused(tmp_path):
    bad = tmp_path / "vehicle.yaml"
    bad.write_text("dt_s: 0.005\nactuators:\n  rotor_time_constant_s: 50.0\n")
    with pytest.raises(ConfigError, match=r"actuators\.rotor_time_constant_s"):
        VehicleSim(config_path=bad)
