"""Baseline controller: gain-scheduled LQR with integral action, as GUAM's baseline in structure.

Reference: NED velocity (feed-forward), optional position hold per axis, heading or heading rate, motors
on/off. An outer loop turns position error into a velocity demand (P gain, speed limits), which is then
rate limited (acceleration limits). The inner loop is an LQR on the heading-frame velocity error, body
rates, roll/pitch about trim and heading error, plus integrators of the velocity and heading errors.

Simplified relative to GUAM: GUAM's LQR outputs virtual accelerations that a weighted pseudo-inverse maps
to the effectors. Here the LQR is designed directly on the 14 effectors (9 rotor speeds, 5 surfaces)
with an effector weight matrix R, which is the optimal weighted allocation for the linear model and
needs no per-step linear algebra. Trims and gains are designed at a grid of (forward, vertical) speeds;
the trims (attitude, effectors) are interpolated bilinearly on the *commanded* speeds, the gains linearly
on commanded forward speed only (the level-flight column: across +-3 m/s climb the gain matrices differ
by 1-2 % at hover and <= 16 % at 40 m/s, and one constant product keeps the batched step cheap).
The tilt limit is enforced through the acceleration limit of the velocity demand (the config checks
accel <= g tan(tilt)), not by a hard clip. Motors off: effectors zero, integrators reset.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from scipy.linalg import solve_continuous_are

from sitl.vehicle.config import ControllerConfig, LimitsConfig
from sitl.vehicle.dynamics import ActuatorCommand, VehicleState
from sitl.vehicle.forces import lin, mat_vec, quat_to_dcm
from sitl.vehicle.params import VehicleParams
from sitl.vehicle.trim import N_INPUT, N_ROTOR, linearise, solve_trims

N_INTEG = 4  # integrators: heading-frame velocity (3), heading
G_M_S2 = 9.80665
TILT_FF_FADE_SPEED_M_S = 15.0  # the tilt feed-forward fades to zero at this forward speed
TILT_FF_GAIN = (
    0.5  # share of the demanded acceleration fed forward (1.0 overshoots 34%: the LQR adds its own)
)


class Reference(NamedTuple):
    """What the autopilot asks of the vehicle (SI, NED); arrays so it is a pytree (batched under vmap)."""

    vel_ned_m_s: jnp.ndarray  # (3,)
    pos_ned_m: jnp.ndarray  # (3,)
    pos_hold: jnp.ndarray  # (3,) 1 = track pos_ned_m on that axis with vel_ned_m_s as feed-forward
    yaw_rad: jnp.ndarray  # ()
    yaw_rate_rad_s: jnp.ndarray  # ()
    yaw_hold: jnp.ndarray  # () 1 = track yaw_rad, 0 = follow yaw_rate_rad_s
    motors_on: jnp.ndarray  # () 0 = disarmed, rotors commanded to zero

    @staticmethod
    def make(
        vel=(0.0, 0.0, 0.0),
        pos=(0.0, 0.0, 0.0),
        pos_hold=(0.0, 0.0, 0.0),
        yaw=0.0,
        yaw_rate=0.0,
        yaw_hold=1.0,
        motors_on=1.0,
    ) -> Reference:
        f = lambda v: jnp.asarray(v, dtype=jnp.float32)  # noqa: E731
        return Reference(f(vel), f(pos), f(pos_hold), f(yaw), f(yaw_rate), f(yaw_hold), f(motors_on))

    @staticmethod
    def hold(pos, yaw) -> Reference:
        """Hold position ``pos`` (NED, m) and heading ``yaw`` (rad)."""
        return Reference.make(pos=pos, pos_hold=(1.0, 1.0, 1.0), yaw=yaw)

    @staticmethod
    def velocity(vel, yaw=None, yaw_rate=0.0) -> Reference:
        """Fly NED velocity ``vel`` (m/s); hold heading ``yaw`` if given, else turn at ``yaw_rate`` (rad/s)."""
        if yaw is None:
            return Reference.make(vel=vel, yaw_rate=yaw_rate, yaw_hold=0.0)
        return Reference.make(vel=vel, yaw=yaw)

    @staticmethod
    def off() -> Reference:
        """Motors off (disarmed)."""
        return Reference.make(yaw_hold=0.0, motors_on=0.0)


class ControllerState(NamedTuple):
    integ: jnp.ndarray  # (4,) integrals of heading-frame velocity error (m) and heading error (rad s)
    vel_cmd_ned_m_s: jnp.ndarray  # (3,) rate-limited velocity demand


class Gains(NamedTuple):
    """Gain schedule over (forward, vertical) commanded speed; numpy at design, constants in the step."""

    speeds_m_s: np.ndarray  # (nf,)
    climbs_m_s: np.ndarray  # (nd,)
    k: np.ndarray  # (nf, nd, 14, 13)
    u_trim: np.ndarray  # (nf, nd, 14)
    att_trim: np.ndarray  # (nf, nd, 2) roll, pitch


def _augment(a, b):
    """Add integrators of heading-frame velocity (rows 0-2 of the state) and yaw (row 8)."""
    n = a.shape[0]
    c = np.zeros((N_INTEG, n))
    c[0, 0] = c[1, 1] = c[2, 2] = c[3, 8] = 1.0
    a_aug = np.block([[a, np.zeros((n, N_INTEG))], [c, np.zeros((N_INTEG, N_INTEG))]])
    return a_aug, np.vstack([b, np.zeros((N_INTEG, b.shape[1]))])


def design_gains(p: VehicleParams, cc: ControllerConfig) -> Gains:
    """Trim and linearise at every grid point, then solve the LQR (continuous Riccati) at each."""
    speeds, climbs = np.array(cc.schedule_speeds_m_s), np.array(cc.schedule_climb_m_s)
    if len(climbs) == 1:
        climbs = np.array([climbs[0], climbs[0] + 1.0])
    grid = np.array([[s, 0.0, c] for s in speeds for c in climbs])
    trims = solve_trims(p, grid)
    a_all, b_all = linearise(p, trims)
    q = np.diag(list(cc.q_velocity) + list(cc.q_rate) + list(cc.q_attitude) + list(cc.q_integral))
    r = np.diag([cc.r_rotor] * (N_ROTOR - 1) + [cc.r_pusher] + [cc.r_surface] * (N_INPUT - N_ROTOR))
    ks = []
    for a, b in zip(a_all, b_all, strict=True):
        a_aug, b_aug = _augment(a, b)
        x = solve_continuous_are(a_aug, b_aug, q, r)
        ks.append(np.linalg.solve(r, b_aug.T @ x))
    shape = (len(speeds), len(climbs))
    return Gains(
        speeds_m_s=speeds,
        climbs_m_s=climbs,
        k=np.stack(ks).reshape(*shape, N_INPUT, -1),
        u_trim=np.stack([t.actuators for t in trims]).reshape(*shape, N_INPUT),
        att_trim=np.array([[t.roll_rad, t.pitch_rad] for t in trims]).reshape(*shape, 2),
    )


def quat_to_euler(q):
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    roll = jnp.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = jnp.arcsin(jnp.clip(2 * (w * y - z * x), -0.999999, 0.999999))
    yaw = jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def _hat_weights(grid: np.ndarray, s):
    """Piecewise-linear interpolation weights of ``s`` (*batch) on ``grid`` (clipped to its ends): (len(grid), *batch)."""
    g = np.asarray(grid, dtype=np.float64)
    s = jnp.clip(s, g[0], g[-1])
    col = lambda a: jnp.asarray(np.reshape(a, (-1,) + (1,) * jnp.ndim(s)), jnp.float32)  # noqa: E731
    lo = np.concatenate([[g[0] - 1.0], g[:-1]])  # left neighbour (a dummy below the first node)
    hi = np.concatenate([g[1:], [g[-1] + 1.0]])
    rise = jnp.clip((s - col(lo)) / col(g - lo), 0.0, 1.0)
    fall = jnp.clip((col(hi) - s) / col(hi - g), 0.0, 1.0)
    return jnp.minimum(rise, fall)


def _outer_flat(a, b):
    """Per-vehicle outer product of ``a`` (i, *batch) and ``b`` (j, *batch), flattened: (i * j, *batch).
    Of the two grid weights it is the bilinear weight of each (forward, vertical) grid point."""
    ab = a[:, None] * b[None, :]
    return jnp.reshape(ab, (-1, *ab.shape[2:]))


def _scheduled_command(gains: Gains, w_fwd, w_down, dx):
    """Scheduled ``u_trim - K dx``: trims bilinear in (forward, vertical) speed, gains linear in forward speed.

    Both are one product of a constant table with a weight vector: ``sum_i w_i (u_trim_i - K_i dx)`` is
    ``[U | -K] @ [w2 ; w (x) dx]`` with the trims ``U`` (14, nf*nd) and the gains laid side by side ``K``
    (14, nf*13). Batched that is one (14, 144) x (144, n) product: no gather, no per-step linear algebra,
    and a product's result is computed once (XLA re-computes cheap elementwise chains in every consumer,
    here each Runge-Kutta stage). The gains are taken at the vertical-speed point nearest 0 (they vary
    little with climb rate; the trims, which do, use both axes). ``dx`` and the weights should come
    materialised (see ``ControlFeatures``): XLA would otherwise recompute them for each of the 117
    products ``w_i dx_j``."""
    return lin(_command_table(gains), jnp.concatenate([_outer_flat(w_fwd, w_down), _outer_flat(w_fwd, dx)]))


def _command_table(gains: Gains) -> np.ndarray:
    """``[U | -K]`` of ``_scheduled_command``: (14, nf*nd + nf*13), float32."""
    nf, nd, n_u, n_x = gains.k.shape
    j0 = int(np.argmin(np.abs(gains.climbs_m_s)))
    trims = np.asarray(gains.u_trim, np.float64).reshape(nf * nd, n_u).T
    k = np.asarray(gains.k[:, j0], np.float64).transpose(1, 0, 2).reshape(n_u, nf * n_x)  # [u, i*13 + j]
    return np.concatenate([trims, -k], axis=1).astype(np.float32)


def _to_heading(c, s, v):
    """Rotate NED vector(s) ``v`` (3, *batch) into the heading frame of yaw (cos ``c``, sin ``s``)."""
    return jnp.stack([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])


def _velocity_demand(lim: LimitsConfig, ref: Reference, x_pos, v_ned, v_cmd_prev, dt):
    """Position loop, speed limits and acceleration (rate) limits -> new velocity demand (NED)."""
    target = ref.vel_ned_m_s + ref.pos_hold * lim.position_gain_1_s * (ref.pos_ned_m - x_pos)
    h_speed = jnp.sqrt(target[0] ** 2 + target[1] ** 2 + 1e-9)
    h_scale = jnp.minimum(1.0, lim.horizontal_speed_max_m_s / h_speed)
    target = jnp.stack(
        [
            target[0] * h_scale,
            target[1] * h_scale,
            jnp.clip(target[2], -lim.climb_speed_max_m_s, lim.descent_speed_max_m_s),
        ]
    )
    dv = target - v_cmd_prev
    dv_h = jnp.sqrt(dv[0] ** 2 + dv[1] ** 2 + 1e-12)
    h_step = jnp.minimum(1.0, lim.horizontal_accel_max_m_s2 * dt / dv_h)
    dv = jnp.stack(
        [
            dv[0] * h_step,
            dv[1] * h_step,
            jnp.clip(dv[2], -lim.vertical_accel_max_m_s2 * dt, lim.vertical_accel_max_m_s2 * dt),
        ]
    )
    on = ref.motors_on > 0.5
    return jnp.where(on, v_cmd_prev + dv, v_ned)


class ControlFeatures(NamedTuple):
    """One controller update up to the scheduled product: the LQR error state and the schedule weights.

    A controller update is ``command(gains, control_features(...)[0])``. The two are separate so that a
    stepping loop can compute the features at the end of one step and the command at the start of the
    next (``model.advance``): the features then cross the loop boundary as stored arrays."""

    dx: jnp.ndarray  # (13, *batch) velocity, rate and attitude errors, integrators
    w_fwd: jnp.ndarray  # (nf, *batch) weights over the forward-speed grid
    w_down: jnp.ndarray  # (nd, *batch) weights over the vertical-speed grid
    motors_on: jnp.ndarray  # (*batch) bool


def control_features(
    gains: Gains,
    lim: LimitsConfig,
    integ_limit: float,
    x: VehicleState,
    cs: ControllerState,
    ref: Reference,
    dt: float,
) -> tuple[ControlFeatures, ControllerState]:
    """Velocity demand, error state and schedule weights of one controller update, and the next memory."""
    roll, pitch, yaw = quat_to_euler(x.quat_wxyz)
    v_ned = mat_vec(quat_to_dcm(x.quat_wxyz), x.vel_body_m_s)
    v_cmd = _velocity_demand(lim, ref, x.pos_ned_m, v_ned, cs.vel_cmd_ned_m_s, dt)
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    v_err = _to_heading(c, s, v_ned - v_cmd)
    v_cmd_h = _to_heading(c, s, v_cmd)
    w_fwd = _hat_weights(gains.speeds_m_s, v_cmd_h[0])
    w_down = _hat_weights(gains.climbs_m_s, v_cmd_h[2])
    att_trim = lin(np.asarray(gains.att_trim, np.float32).reshape(-1, 2).T, _outer_flat(w_fwd, w_down))
    on = ref.motors_on > 0.5
    # Acceleration feed-forward (as PX4 feeds its trajectory's acceleration forward): the tilt that the
    # demanded horizontal acceleration needs is added to the trim attitude, so the attitude leads the
    # velocity instead of waiting for a velocity error. Faded out towards wing-borne flight, where the
    # pusher, not the tilt, accelerates the aircraft.
    a_cmd_h = _to_heading(c, s, (v_cmd - cs.vel_cmd_ned_m_s) / dt) * (on * TILT_FF_GAIN)
    fade = jnp.clip(1.0 - jnp.abs(v_cmd_h[0]) / TILT_FF_FADE_SPEED_M_S, 0.0, 1.0)
    roll_ff = jnp.arctan2(a_cmd_h[1], G_M_S2) * fade
    pitch_ff = -jnp.arctan2(a_cmd_h[0], G_M_S2) * fade
    yaw_err = (
        jnp.clip(jnp.arctan2(jnp.sin(yaw - ref.yaw_rad), jnp.cos(yaw - ref.yaw_rad)), -0.5, 0.5)
        * ref.yaw_hold
    )
    yaw_rate_ff = (1.0 - ref.yaw_hold) * jnp.clip(
        ref.yaw_rate_rad_s, -lim.yaw_rate_max_rad_s, lim.yaw_rate_max_rad_s
    )
    omega = x.omega_body_rad_s
    rate_err = jnp.stack([omega[0], omega[1], omega[2] - yaw_rate_ff])
    dx = jnp.concatenate(
        [
            v_err,
            rate_err,
            jnp.stack([roll - att_trim[0] - roll_ff, pitch - att_trim[1] - pitch_ff, yaw_err]),
            cs.integ,
        ]
    )
    integ = jnp.clip(cs.integ + dt * jnp.concatenate([v_err, yaw_err[None]]), -integ_limit, integ_limit)
    return ControlFeatures(dx, w_fwd, w_down, on), ControllerState(jnp.where(on, integ, 0.0), v_cmd)


def command(gains: Gains, f: ControlFeatures) -> ActuatorCommand:
    """The scheduled actuator command of ``f`` (zero with the motors off)."""
    u = _scheduled_command(gains, f.w_fwd, f.w_down, f.dx)
    return ActuatorCommand(
        rotor_rad_s=jnp.where(f.motors_on, u[:N_ROTOR], 0.0),
        surface_rad=jnp.where(f.motors_on, u[N_ROTOR:], 0.0),
    )
