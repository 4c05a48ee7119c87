"""The pure simulator: a static ``VehicleModel``, the evolving ``SimState``, and free functions of the two.

In the style of Brax's pipelines, every function takes the model first and the state second and is pure::

    model = make_model(load_vehicle_config())
    state = hover_state(model, pos_ned_m, yaw_rad, seed)          # or ground_state
    state = advance(model, state, Reference.hold(pos, yaw), 200)  # 1 s at 200 Hz, one lax.scan
    obs = observe(model, state)                                   # an Observation pytree

They run under ``jax.jit``, ``jax.grad`` and ``jax.vmap`` (``jax.vmap(lambda s, r: advance(model, s, r, n))``).
Shapes in the docstrings are for one vehicle; a batch adds trailing axes (batch-last, the fast layout:
forces.py says why) or, under ``jax.vmap``, a leading one. ``VehicleSim`` (sim.py) is the thin jitted
wrapper the SITL and the analyses call: it adds the batch layout, the device split and the host copy.

The model is a pytree with no leaves (``jax.tree_util.register_static``, compared by identity): under
``jax.jit`` its arrays are compile-time constants, which XLA folds into the step, and its Python settings
(integrator, whether turbulence is on) choose what is traced. A different model is a new compilation.
Numbers are float32 (JAX's default, faster than float64 on CPU); time is kept as an int32 step count so
it does not drift.
"""

from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from msgs.attitude import euler_to_quat
from sitl.vehicle import controller as ctl
from sitl.vehicle.config import LimitsConfig, VehicleConfig
from sitl.vehicle.controller import ControllerState, Gains, Reference
from sitl.vehicle.dynamics import VehicleState, specific_force_body, step
from sitl.vehicle.environment import WindState, advance_wind, init_wind
from sitl.vehicle.forces import mat_t_vec, quat_to_dcm, sum0
from sitl.vehicle.params import VehicleParams, make_params

log = logging.getLogger(__name__)

CACHE_DIR = Path(os.environ.get("VTOL_CACHE_DIR", Path.home() / ".cache" / "vtol-landing"))
# What the gain design reads (the trim solver takes its Euler-to-quaternion from msgs/attitude.py).
_SOURCES = ("config.py", "params.py", "forces.py", "trim.py", "controller.py", "../../msgs/attitude.py")


@jax.tree_util.register_static
@dataclass(frozen=True, eq=False)
class VehicleModel:
    """Everything about one simulated vehicle that does not change while it flies (see the module doc)."""

    params: VehicleParams  # airframe, actuators, gear and wind settings, SI (params.py)
    gains: Gains  # trims and LQR gains over the speed schedule (controller.py)
    dt_s: float  # physics step, s (0.005: 200 Hz)
    limits: LimitsConfig  # the velocity loop's speed, acceleration and yaw-rate limits
    integrator_limit: float  # clamp of the controller's integrators (m, rad s)


class SimState(NamedTuple):
    """Everything that evolves: vehicle, controller memory, wind (with its PRNG key) and the step count."""

    step_index: jnp.ndarray  # () int32, t = step_index * dt_s
    vehicle: VehicleState
    ctrl: ControllerState
    wind: WindState
    wind_ned_m_s: jnp.ndarray  # (3,) wind used in the last step


class Observation(NamedTuple):
    """Truth read-out of a ``SimState`` (``observe``). Inside JAX the leaves are float32 arrays and an int32
    step index; ``VehicleSim.observe`` hands the same fields to the host as float64 numpy arrays and
    Python scalars. Shapes for one vehicle."""

    step_index: jnp.ndarray  # () int32: sim time is step_index * dt_s
    pos_ned_m: jnp.ndarray  # (3,) CG position, local NED
    vel_ned_m_s: jnp.ndarray  # (3,)
    vel_body_m_s: jnp.ndarray  # (3,)
    quat_wxyz: jnp.ndarray  # (4,) body-to-NED, scalar first
    euler_rad: jnp.ndarray  # (3,) roll, pitch, yaw
    omega_body_rad_s: jnp.ndarray  # (3,) body rates p, q, r
    specific_force_body_m_s2: jnp.ndarray  # (3,) what an accelerometer at the CG reads
    height_agl_m: jnp.ndarray  # () lowest gear point above the ground (negative while compressed)
    rotor_speed_rad_s: jnp.ndarray  # (9,) 8 lift rotors then pusher

    @property
    def on_ground(self):
        """Any gear point in contact."""
        return self.height_agl_m < 0.0


# ---- building a model ---------------------------------------------------------------------------
def enable_compilation_cache() -> None:
    """Turn on JAX's persistent compilation cache under CACHE_DIR/jax (idempotent)."""
    path = CACHE_DIR / "jax"
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)


def _gains_path(cfg: VehicleConfig) -> Path:
    h = hashlib.sha256(cfg.model_dump_json().encode())
    here = Path(__file__).parent
    for name in _SOURCES:
        h.update((here / name).read_bytes())
    return CACHE_DIR / "gains" / f"{h.hexdigest()[:24]}.npz"


def load_or_design_gains(p: VehicleParams, cfg: VehicleConfig) -> Gains:
    """Designed gains from the disk cache, or design them (trim + LQR) and store them."""
    path = _gains_path(cfg)
    if path.is_file():
        with np.load(path) as z:
            return Gains(**{f: z[f] for f in Gains._fields})
    gains = ctl.design_gains(p, cfg.controller)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
    np.savez(tmp, **gains._asdict())
    tmp.replace(path)
    log.info("designed gains at %d trim points, cached in %s", gains.k.shape[0] * gains.k.shape[1], path)
    return gains


def make_model(cfg: VehicleConfig) -> VehicleModel:
    """The model of ``cfg``: airframe parameters and the controller gains (designed, or from the cache,
    which is keyed by a hash of the config and the model's sources)."""
    params = make_params(cfg)
    gains = load_or_design_gains(params, cfg)
    return VehicleModel(params, gains, cfg.dt_s, cfg.limits, cfg.controller.integrator_limit)


def hover_rotor_speed_rad_s(model: VehicleModel) -> np.ndarray:
    """Trimmed rotor speeds at hover (first grid point: 0 m/s forward, the vertical speed nearest 0)."""
    j = int(np.argmin(np.abs(model.gains.climbs_m_s)))
    return model.gains.u_trim[0, j, :9].copy()


# ---- initial states -----------------------------------------------------------------------------
def _initial_state(model: VehicleModel, pos, yaw, seed, airborne: bool) -> SimState:
    j = int(np.argmin(np.abs(model.gains.climbs_m_s)))
    roll, pitch = model.gains.att_trim[0, j] if airborne else (0.0, 0.0)
    rotor = model.gains.u_trim[0, j, :9] if airborne else np.zeros(9)
    f32 = partial(jnp.asarray, dtype=jnp.float32)
    veh = VehicleState(
        pos_ned_m=f32(pos),
        vel_body_m_s=f32(np.zeros(3)),
        quat_wxyz=f32(euler_to_quat(roll, pitch, yaw)),
        omega_body_rad_s=f32(np.zeros(3)),
        rotor_rad_s=f32(rotor),
        surface_rad=f32(np.zeros(5)),
    )
    ctrl_state = ControllerState(f32(np.zeros(ctl.N_INTEG)), f32(np.zeros(3)))
    wind_ned = f32(model.params.wind_steady_ned)
    return SimState(jnp.asarray(0, dtype=jnp.int32), veh, ctrl_state, init_wind(int(seed)), wind_ned)


def hover_state(model: VehicleModel, pos_ned_m, yaw_rad: float, seed: int = 0) -> SimState:
    """Trimmed hover at ``pos_ned_m`` with heading ``yaw_rad``; ``seed`` seeds the turbulence."""
    return _initial_state(model, np.asarray(pos_ned_m, dtype=float), yaw_rad, seed, airborne=True)


def ground_state(model: VehicleModel, pos_ned_m, yaw_rad: float, seed: int = 0) -> SimState:
    """Resting on the gear at ``pos_ned_m``'s north/east (down is set from the static gear deflection)."""
    p = model.params
    deflection = p.mass_kg * p.gravity_m_s2 / (4 * p.gear_k)
    pos = np.asarray(pos_ned_m, dtype=float).copy()
    pos[2] = -(p.gear_pos_m[0, 2] - deflection)  # every gear point sits gear height below the CG
    return _initial_state(model, pos, yaw_rad, seed, airborne=False)


# ---- stepping -----------------------------------------------------------------------------------
def _features(model: VehicleModel, s: SimState, ref: Reference):
    """The controller's update at ``s`` up to its scheduled product -> (features, next controller memory)."""
    return ctl.control_features(
        model.gains, model.limits, model.integrator_limit, s.vehicle, s.ctrl, ref, model.dt_s
    )


def _physics_step(model: VehicleModel, s: SimState, features, ctrl_next) -> SimState:
    """Wind, the controller's command from ``features`` (computed at ``s``), and the vehicle over one step."""
    p, dt = model.params, model.dt_s
    x = s.vehicle
    height = -x.pos_ned_m[2]
    v_air = x.vel_body_m_s - mat_t_vec(quat_to_dcm(x.quat_wxyz), s.wind_ned_m_s)
    airspeed = jnp.sqrt(sum0(v_air * v_air) + 1e-6)
    wind_state, wind_ned = advance_wind(p, s.wind, height, airspeed, dt)
    x_next = step(p, x, ctl.command(model.gains, features), wind_ned, dt)
    return SimState(s.step_index + 1, x_next, ctrl_next, wind_state, wind_ned)


def sim_step(model: VehicleModel, s: SimState, ref: Reference) -> SimState:
    """One 200 Hz step: controller, wind, vehicle."""
    return _physics_step(model, s, *_features(model, s, ref))


def advance(model: VehicleModel, s: SimState, ref: Reference, n_steps: int) -> SimState:
    """``n_steps`` of ``sim_step`` under a constant reference, as one ``lax.scan`` (``n_steps`` static).

    Pipelined: each iteration finishes a step and computes the controller's features for the next, so the
    features enter the next iteration's command as stored arrays (a loop boundary is one XLA does not fuse
    across; fused, it re-computed the error state for each product of the gain schedule, 40% of a batched
    step). The same arithmetic as repeated ``sim_step``; one feature update per call is not used, so a
    single step (the realtime SITL's 200 Hz tick) is just ``sim_step``."""
    if n_steps == 1:
        return sim_step(model, s, ref)

    def body(carry, _):
        state, features, ctrl_next = carry
        state = _physics_step(model, state, features, ctrl_next)
        return (state, *_features(model, state, ref)), None

    carry, _ = jax.lax.scan(body, (s, *_features(model, s, ref)), None, length=n_steps)
    return carry[0]


def observe(model: VehicleModel, s: SimState) -> Observation:
    """The truth of ``s``: NED and body velocities, attitude, rates, accelerometer, gear height, rotors."""
    x = s.vehicle
    dcm = quat_to_dcm(x.quat_wxyz)
    gear_down = x.pos_ned_m[2] + jnp.sum(model.params.gear_pos_m * dcm[2][None, :], axis=1)
    f32 = partial(jnp.asarray, dtype=jnp.float32)
    return Observation(
        step_index=s.step_index.astype(jnp.int32),
        pos_ned_m=f32(x.pos_ned_m),
        vel_ned_m_s=f32(dcm @ x.vel_body_m_s),
        vel_body_m_s=f32(x.vel_body_m_s),
        quat_wxyz=f32(x.quat_wxyz),
        euler_rad=f32(jnp.stack(ctl.quat_to_euler(x.quat_wxyz))),
        omega_body_rad_s=f32(x.omega_body_rad_s),
        specific_force_body_m_s2=f32(specific_force_body(model.params, x, s.wind_ned_m_s)),
        height_agl_m=-f32(jnp.max(gear_down)),
        rotor_speed_rad_s=f32(x.rotor_rad_s),
    )
