"""Rigid-body 6-DOF dynamics with rotor-speed and surface actuators; one pure RK4 step.

``step(params, state, command, wind_ned, dt)`` is pure and jittable. Arrays are component-first, so a
batch is laid out batch-last (trailing axes, ``(3, n)``: forces.py) and runs through this same function;
``jax.vmap`` over it also works and gives the same numbers (2.4x slower on CPU).
The wind is held constant over a step (it is advanced once per step by ``environment.py``).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from sitl.vehicle.config import Integrator
from sitl.vehicle.forces import cross, lin, mat_vec, quat_to_dcm, sum0, total_loads
from sitl.vehicle.params import VehicleParams


class VehicleState(NamedTuple):
    """Physical state. Shapes for one vehicle; a batch adds trailing axes, ``(3, n)`` etc. (see forces.py),
    or a leading one under ``jax.vmap``."""

    pos_ned_m: jnp.ndarray  # (3,) CG position, local NED
    vel_body_m_s: jnp.ndarray  # (3,) inertial velocity in body axes
    quat_wxyz: jnp.ndarray  # (4,) body-to-NED attitude, scalar first
    omega_body_rad_s: jnp.ndarray  # (3,) body rates p, q, r
    rotor_rad_s: jnp.ndarray  # (9,) 8 lift rotors then pusher
    surface_rad: jnp.ndarray  # (5,) flaperon L, R, elevator L, R, rudder


class ActuatorCommand(NamedTuple):
    """Actuator demands from the controller (clipped to limits inside the actuator models)."""

    rotor_rad_s: jnp.ndarray  # (9,)
    surface_rad: jnp.ndarray  # (5,)


def rigid_body_rates(p: VehicleParams, x: VehicleState, force_b, moment_b):
    """Time derivatives of position, body velocity, quaternion and body rates given loads."""
    dcm = quat_to_dcm(x.quat_wxyz)
    v, w = x.vel_body_m_s, x.omega_body_rad_s
    g_body = dcm[2] * p.gravity_m_s2  # dcm.T @ [0, 0, g]
    v_dot = force_b / p.mass_kg + g_body - cross(w, v)
    w_dot = lin(p.inertia_inv, moment_b - cross(w, lin(p.inertia_kgm2, w)))
    q0, q1, q2, q3 = x.quat_wxyz
    wx, wy, wz = w
    q_dot = 0.5 * jnp.stack(
        [
            -q1 * wx - q2 * wy - q3 * wz,
            q0 * wx + q2 * wz - q3 * wy,
            q0 * wy - q1 * wz + q3 * wx,
            q0 * wz + q1 * wy - q2 * wx,
        ]
    )
    return mat_vec(dcm, v), v_dot, q_dot, w_dot


def _loads(p: VehicleParams, x: VehicleState, wind_ned):
    return total_loads(
        p,
        x.pos_ned_m,
        x.vel_body_m_s,
        x.quat_wxyz,
        x.omega_body_rad_s,
        x.rotor_rad_s,
        x.surface_rad,
        wind_ned,
    )


def derivative(p: VehicleParams, x: VehicleState, cmd: ActuatorCommand, wind_ned) -> VehicleState:
    """Continuous-time state derivative."""
    force_b, moment_b = _loads(p, x, wind_ned)
    p_dot, v_dot, q_dot, w_dot = rigid_body_rates(p, x, force_b, moment_b)
    rotor_dot = (jnp.clip(cmd.rotor_rad_s, 0.0, p.rotor_max_rad_s) - x.rotor_rad_s) / p.rotor_tau_s
    surf_target = jnp.clip(cmd.surface_rad, -p.surface_max, p.surface_max)
    surf_dot = jnp.clip(p.surface_bw * (surf_target - x.surface_rad), -p.surface_rate_max, p.surface_rate_max)
    return VehicleState(p_dot, v_dot, q_dot, w_dot, rotor_dot, surf_dot)


def _axpy(a, dx: VehicleState, x: VehicleState) -> VehicleState:
    return jax.tree_util.tree_map(lambda d, s: s + a * d, dx, x)


def step(p: VehicleParams, x: VehicleState, cmd: ActuatorCommand, wind_ned, dt: float) -> VehicleState:
    """One fixed Runge-Kutta step of ``dt`` seconds (classic RK4, or Heun's RK2 if configured, which
    halves the cost); the quaternion is renormalised."""
    k1 = derivative(p, x, cmd, wind_ned)
    if p.integrator == Integrator.RK2:
        k2 = derivative(p, _axpy(dt, k1, x), cmd, wind_ned)
        incr = jax.tree_util.tree_map(lambda a, b: (a + b) * (dt / 2.0), k1, k2)
    else:
        k2 = derivative(p, _axpy(0.5 * dt, k1, x), cmd, wind_ned)
        k3 = derivative(p, _axpy(0.5 * dt, k2, x), cmd, wind_ned)
        k4 = derivative(p, _axpy(dt, k3, x), cmd, wind_ned)
        incr = jax.tree_util.tree_map(lambda a, b, c, d: (a + 2 * b + 2 * c + d) * (dt / 6.0), k1, k2, k3, k4)
    out = jax.tree_util.tree_map(jnp.add, x, incr)
    q = out.quat_wxyz * jax.lax.rsqrt(sum0(out.quat_wxyz**2))
    return out._replace(quat_wxyz=q, rotor_rad_s=jnp.clip(out.rotor_rad_s, 0.0, p.rotor_max_rad_s))


def specific_force_body(p: VehicleParams, x: VehicleState, wind_ned) -> jnp.ndarray:
    """What an accelerometer at the CG reads: non-gravity force over mass, body axes (m/s^2)."""
    return _loads(p, x, wind_ned)[0] / p.mass_kg
