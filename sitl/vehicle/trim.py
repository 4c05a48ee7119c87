"""Trim solver and JAX linearisation of the vehicle at trim points (design time only, never per step).

A trim point is steady flight at a heading-frame velocity (forward ``u``, zero lateral, vertical ``w``,
NED down positive) with zero rates and heading 0. Unknowns are roll, pitch, the 9 rotor speeds and the
5 surfaces (16 unknowns, 6 equations); a weighted minimum-norm Gauss-Newton iteration picks the solution
that spreads the work as the weights ask (rotors cheap, pitch and roll dear, surfaces in between).
The linear model for the LQR design has state ``[v_ned(3), omega_body(3), roll, pitch, yaw]`` and the
14 actuator demands as input; actuator lags are neglected in the design (they are much faster than the
closed loop) but simulated.
"""

from __future__ import annotations

import logging
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from msgs.attitude import euler_to_quat
from sitl.vehicle.forces import total_loads
from sitl.vehicle.params import VehicleParams

log = logging.getLogger(__name__)

N_ROTOR, N_SURF = 9, 5
N_INPUT = N_ROTOR + N_SURF
_TRIM_ALT_M = 10.0  # trim and linearise near the landing height, gear clear of the ground
_UNKNOWN_WEIGHT = np.array([1e4, 1e4] + [1e-4] * 8 + [3e-4] + [1.0] * N_SURF)  # roll, pitch, rotors, surfaces


def euler_dcm(roll, pitch, yaw):
    """Body-to-NED rotation for ZYX Euler angles."""
    cr, sr, cp, sp, cy, sy = (
        jnp.cos(roll),
        jnp.sin(roll),
        jnp.cos(pitch),
        jnp.sin(pitch),
        jnp.cos(yaw),
        jnp.sin(yaw),
    )
    return jnp.array(
        [
            [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
            [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
            [-sp, sr * cp, cr * cp],
        ]
    )


def design_dynamics(p: VehicleParams, x: jnp.ndarray, u: jnp.ndarray) -> jnp.ndarray:
    """Rigid-body dynamics in design coordinates ``[v_ned, omega, roll, pitch, yaw]`` with actuators instant."""
    v_ned, omega = x[0:3], x[3:6]
    roll, pitch, yaw = x[6], x[7], x[8]
    dcm = euler_dcm(roll, pitch, yaw)
    v_body = dcm.T @ v_ned
    pos = jnp.array([0.0, 0.0, -_TRIM_ALT_M])
    force, moment = total_loads(
        p, pos, v_body, euler_to_quat(roll, pitch, yaw, xp=jnp), omega, u[:N_ROTOR], u[N_ROTOR:], jnp.zeros(3)
    )
    a_ned = dcm @ force / p.mass_kg + jnp.array([0.0, 0.0, p.gravity_m_s2])
    w_dot = p.inertia_inv @ (moment - jnp.cross(omega, p.inertia_kgm2 @ omega))
    sr, cr, tp = jnp.sin(roll), jnp.cos(roll), jnp.tan(pitch)
    euler_dot = jnp.array(
        [
            omega[0] + (sr * omega[1] + cr * omega[2]) * tp,
            cr * omega[1] - sr * omega[2],
            (sr * omega[1] + cr * omega[2]) / jnp.cos(pitch),
        ]
    )
    return jnp.concatenate([a_ned, w_dot, euler_dot])


class TrimPoint(NamedTuple):
    """Steady flight at heading-frame velocity ``vel_h_m_s``: attitude, actuators, residual (m/s^2, rad/s^2)."""

    vel_h_m_s: np.ndarray  # (3,)
    roll_rad: float
    pitch_rad: float
    actuators: np.ndarray  # (14,)
    residual: float


def _unknowns_to_xu(vel_h, y):
    x = jnp.concatenate([vel_h, jnp.zeros(3), jnp.array([y[0], y[1], 0.0])])
    return x, y[2:]


def solve_trims(p: VehicleParams, vel_h_grid: np.ndarray, iters: int = 40) -> list[TrimPoint]:
    """Trim at every row of ``vel_h_grid`` (n, 3) together (vmapped residual and Jacobian, numpy steps)."""

    def residual(vel_h, y):
        x, u = _unknowns_to_xu(vel_h, y)
        return design_dynamics(p, x, u)[:6]

    res_jac = jax.jit(jax.vmap(lambda v, y: (residual(v, y), jax.jacfwd(residual, argnums=1)(v, y))))
    n = vel_h_grid.shape[0]
    y = np.zeros((n, 2 + N_INPUT))
    y[:, 2:10] = 99.0
    y[:, 10] = np.where(vel_h_grid[:, 0] > 0.5, 150.0, 0.0)
    w_inv = 1.0 / _UNKNOWN_WEIGHT
    vel = jnp.asarray(vel_h_grid, dtype=jnp.float32)
    for _ in range(iters):
        r, jac = (np.asarray(a, dtype=np.float64) for a in res_jac(vel, jnp.asarray(y, dtype=jnp.float32)))
        for i in range(n):
            jw = jac[i] * w_inv
            step = jw.T @ np.linalg.solve(jac[i] @ jw.T + 1e-9 * np.eye(6), r[i])
            y[i] -= step
        y[:, 2:11] = np.clip(y[:, 2:11], 0.0, p.rotor_max_rad_s)
        y[:, 11:] = np.clip(y[:, 11:], -p.surface_max, p.surface_max)
    r, _ = res_jac(vel, jnp.asarray(y, dtype=jnp.float32))
    out = []
    for i in range(n):
        resid = float(np.max(np.abs(np.asarray(r[i]))))
        if resid > 1e-3:
            log.warning("trim at %s m/s did not converge (residual %.2e)", vel_h_grid[i], resid)
        out.append(TrimPoint(vel_h_grid[i].copy(), float(y[i, 0]), float(y[i, 1]), y[i, 2:].copy(), resid))
    return out


def linearise(p: VehicleParams, trims: list[TrimPoint]) -> tuple[np.ndarray, np.ndarray]:
    """A (n, 9, 9) and B (n, 9, 14) of ``design_dynamics`` at each trim point (jax.jacfwd)."""
    xs = np.stack([np.concatenate([t.vel_h_m_s, np.zeros(3), [t.roll_rad, t.pitch_rad, 0.0]]) for t in trims])
    us = np.stack([t.actuators for t in trims])
    f = jax.jit(jax.vmap(jax.jacfwd(lambda x, u: design_dynamics(p, x, u), argnums=(0, 1))))
    a, b = f(jnp.asarray(xs, dtype=jnp.float32), jnp.asarray(us, dtype=jnp.float32))
    return np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
