"""Closed-loop checks of the baseline controller: step responses, descent, heading, position hold, schedule."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.vehicle import Reference, VehicleSim

CHUNK = 20  # 0.1 s per sample


@pytest.fixture(scope="module")
def sim() -> VehicleSim:
    return VehicleSim()


def trace(sim, state, ref, seconds):
    """Observations every 0.1 s."""
    out = []
    for _ in range(round(seconds / (CHUNK * sim.dt_s))):
        state = sim.advance(state, ref, CHUNK)
        out.append(sim.observe(state))
    return state, out


def test_velocity_step_north_2_m_s(sim):
    start = np.array([0.0, 0.0, -40.0])
    _, obs = trace(sim, sim.hover_state(start, 0.0), Reference.velocity([2.0, 0.0, 0.0], yaw=0.0), 12.0)
    v_n = np.array([o.vel_ned_m_s[0] for o in obs])
    t = np.array([o.step_index * sim.dt_s for o in obs])
    assert t[np.argmax(v_n >= 1.8)] <= 6.0 and v_n.max() >= 1.8  # 90% within 6 s
    assert v_n.max() < 2.4  # overshoot < 20%
    assert max(abs(o.pos_ned_m[2] - start[2]) for o in obs) < 0.5  # altitude kept
    assert abs(v_n[-1] - 2.0) < 0.1
    assert max(abs(o.vel_ned_m_s[1]) for o in obs) < 0.2  # no cross-coupling to speak of


def test_velocity_step_in_heading_frame_with_yaw(sim):
    """East at 2 m/s while pointing 60 deg off: the heading-frame loops must mix correctly."""
    _, obs = trace(
        sim, sim.hover_state([0.0, 0.0, -40.0], 1.05), Reference.velocity([0.0, 2.0, 0.0], yaw=1.05), 10.0
    )
    np.testing.assert_allclose(obs[-1].vel_ned_m_s, [0.0, 2.0, 0.0], atol=0.12)
    assert abs(obs[-1].euler_rad[2] - 1.05) < 0.02


def test_descent_1_m_s_is_tracked(sim):
    _, obs = trace(
        sim, sim.hover_state([0.0, 0.0, -80.0], 0.0), Reference.velocity([0.0, 0.0, 1.0], yaw=0.0), 12.0
    )
    steady = np.array([o.vel_ned_m_s[2] for o in obs[-40:]])
    assert np.all(np.abs(steady - 1.0) < 0.1)
    assert max(np.hypot(*o.vel_ned_m_s[:2]) for o in obs) < 0.05


def test_position_hold_returns_to_target(sim):
    target = np.array([5.0, -3.0, -45.0])
    _, obs = trace(sim, sim.hover_state([0.0, 0.0, -40.0], 0.0), Reference.hold(target, 0.0), 20.0)
    assert np.linalg.norm(obs[-1].pos_ned_m - target) < 0.3
    assert max(np.hypot(*o.vel_ned_m_s[:2]) for o in obs) <= sim.config.limits.horizontal_speed_max_m_s


def test_heading_change_and_yaw_rate(sim):
    state, obs = trace(
        sim, sim.hover_state([0.0, 0.0, -40.0], 0.0), Reference.hold([0.0, 0.0, -40.0], 0.6), 20.0
    )
    assert abs(obs[-1].euler_rad[2] - 0.6) < 0.03
    assert np.linalg.norm(obs[-1].pos_ned_m - [0.0, 0.0, -40.0]) < 0.3
    _, obs = trace(sim, state, Reference.velocity([0.0, 0.0, 0.0], yaw=None, yaw_rate=0.1), 10.0)
    rates = np.array([o.omega_body_rad_s[2] for o in obs[-20:]])
    assert np.all(np.abs(rates - 0.1) < 0.02)


def test_transition_to_cruise_is_scheduled_and_holds_altitude(sim):
    """Accelerate to 30 m/s: the pusher takes over from tilting, the wing unloads the lift rotors."""
    state, obs = trace(
        sim, sim.hover_state([0.0, 0.0, -100.0], 0.0), Reference.velocity([30.0, 0.0, 0.0], yaw=0.0), 25.0
    )
    last = obs[-1]
    assert abs(last.vel_ned_m_s[0] - 30.0) < 0.5
    assert max(abs(o.pos_ned_m[2] + 100.0) for o in obs) < 2.0
    assert last.rotor_speed_rad_s[8] > 80.0  # pusher doing the work
    assert abs(last.euler_rad[1]) < 0.1  # not flying on tilt alone
    assert np.mean(last.rotor_speed_rad_s[:8]) < np.mean(sim.hover_rotor_speed_rad_s[:8])  # wing lift
    assert max(abs(o.euler_rad[1]) for o in obs) < sim.config.limits.tilt_max_rad
