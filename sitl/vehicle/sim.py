"""``VehicleSim``: the GUAM Lift+Cruise with its baseline controller, wind and ground, stepped at 200 Hz.

The SITL calls ``advance(state, ref, n_steps)`` (a jitted ``lax.scan``). Analyses run many vehicles with
``advance_batch`` on states stacked along a leading axis (``stack``): the same step functions run on the
batch laid out batch-last (forces.py says why), and the batch is split over the CPU devices if the
process has several (``XLA_FLAGS=--xla_force_host_platform_device_count=N``). ``jax.vmap`` of
``step_fn`` or ``advance`` gives the same numbers at 2.4x the cost. Designed gains are cached on disk
keyed by a hash of the config and the model sources, and JAX's persistent compilation cache is enabled,
so a fresh process starts fast. Numbers are float32 (JAX's default, faster than float64 on CPU); time is kept as an int32 step count so
it does not drift, and the hover-hold test (< 0.1 m in 30 s) passes with metres of margin over rounding.
"""

from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from msgs.attitude import euler_to_quat
from sitl.vehicle import controller as ctl
from sitl.vehicle.config import VehicleConfig, load_vehicle_config
from sitl.vehicle.controller import ControllerState, Gains, Reference
from sitl.vehicle.dynamics import VehicleState, specific_force_body, step
from sitl.vehicle.environment import WindState, advance_wind, init_wind
from sitl.vehicle.forces import mat_t_vec, quat_to_dcm, sum0
from sitl.vehicle.params import VehicleParams, make_params

log = logging.getLogger(__name__)

CACHE_DIR = Path(os.environ.get("VTOL_CACHE_DIR", Path.home() / ".cache" / "vtol-landing"))
# What the gain design reads (the trim solver takes its Euler-to-quaternion from msgs/attitude.py).
_SOURCES = ("config.py", "params.py", "forces.py", "trim.py", "controller.py", "../../msgs/attitude.py")


def enable_compilation_cache() -> None:
    """Turn on JAX's persistent compilation cache under CACHE_DIR/jax (idempotent)."""
    path = CACHE_DIR / "jax"
    path.mkdir(parents=True, exist_ok=True)
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)


class SimState(NamedTuple):
    """Everything that evolves: vehicle, controller memory, wind (with its PRNG key) and the step count."""

    step_index: jnp.ndarray  # () int32, t = step_index * dt
    vehicle: VehicleState
    ctrl: ControllerState
    wind: WindState
    wind_ned_m_s: jnp.ndarray  # (3,) wind used in the last step


@dataclass(frozen=True)
class Observation:
    """Truth read-out of one SimState (numpy / float)."""

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    vel_body_m_s: np.ndarray
    quat_wxyz: np.ndarray
    euler_rad: np.ndarray  # roll, pitch, yaw
    omega_body_rad_s: np.ndarray
    specific_force_body_m_s2: np.ndarray
    on_ground: bool  # any gear point in contact
    height_agl_m: float  # height of the lowest gear point above the ground (negative while compressed)
    rotor_speed_rad_s: np.ndarray  # (9,)


def _obs_slices() -> dict[str, slice]:
    sizes = {"pos": 3, "vel_ned": 3, "vel_body": 3, "quat": 4, "euler": 3, "omega": 3, "f_spec": 3,
             "gear_down_max": 1, "rotor": 9}  # fmt: skip
    out, i = {}, 0
    for k, n in sizes.items():
        out[k], i = slice(i, i + n), i + n
    return out


OBS_SLICES = _obs_slices()  # then the bit-cast step index, last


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


def _features(gains: Gains, cfg: VehicleConfig, s: SimState, ref: Reference):
    """The controller's update at ``s`` up to its scheduled product -> (features, next controller memory)."""
    return ctl.control_features(gains, cfg.limits, cfg.controller.integrator_limit, s.vehicle, s.ctrl, ref, cfg.dt_s)


def _physics_step(p: VehicleParams, gains: Gains, cfg: VehicleConfig, s: SimState, features, ctrl_next) -> SimState:
    """Wind, the controller's command from ``features`` (computed at ``s``), and the vehicle over one step."""
    dt = cfg.dt_s
    x = s.vehicle
    height = -x.pos_ned_m[2]
    v_air = x.vel_body_m_s - mat_t_vec(quat_to_dcm(x.quat_wxyz), s.wind_ned_m_s)
    airspeed = jnp.sqrt(sum0(v_air * v_air) + 1e-6)
    wind_state, wind_ned = advance_wind(p, s.wind, height, airspeed, dt)
    x_next = step(p, x, ctl.command(gains, features), wind_ned, dt)
    return SimState(s.step_index + 1, x_next, ctrl_next, wind_state, wind_ned)


def sim_step(p: VehicleParams, gains: Gains, cfg: VehicleConfig, s: SimState, ref: Reference) -> SimState:
    """One 200 Hz step: controller, wind, vehicle (pure; vmap it for many vehicles)."""
    return _physics_step(p, gains, cfg, s, *_features(gains, cfg, s, ref))


def advance_steps(p: VehicleParams, gains: Gains, cfg: VehicleConfig, s: SimState, ref: Reference, n_steps: int):
    """``n_steps`` of ``sim_step`` under a constant reference, as one ``lax.scan``.

    Pipelined: each iteration finishes a step and computes the controller's features for the next, so the
    features enter the next iteration's command as stored arrays (a loop boundary is one XLA does not fuse
    across; fused, it re-computed the error state for each product of the gain schedule, 40% of a batched
    step). The same arithmetic as repeated ``sim_step``; one feature update per call is not used, so a
    single step (the realtime SITL's 200 Hz tick) is just ``sim_step``."""
    if n_steps == 1:
        return sim_step(p, gains, cfg, s, ref)

    def body(carry, _):
        state, features, ctrl_next = carry
        state = _physics_step(p, gains, cfg, state, features, ctrl_next)
        return (state, *_features(gains, cfg, state, ref)), None

    carry, _ = jax.lax.scan(body, (s, *_features(gains, cfg, s, ref)), None, length=n_steps)
    return carry[0]


class VehicleSim:
    """Loads ``configs/vehicle.yaml`` (with dotted ``overrides``), designs or loads the controller gains."""

    def __init__(self, config_path: str | Path | None = None, overrides: dict[str, Any] | None = None):
        enable_compilation_cache()
        self.config = load_vehicle_config(config_path, overrides)
        self.params = make_params(self.config)
        self.gains = load_or_design_gains(self.params, self.config)
        self.dt_s = self.config.dt_s
        self._advance = jax.jit(self._advance_impl, static_argnums=2)
        self._observe = jax.jit(self._observe_impl)
        self._advance_observe = jax.jit(self._advance_observe_impl, static_argnums=2)
        self._advance_batch = jax.jit(self._advance_batch_impl, static_argnums=2)

    @property
    def hover_rotor_speed_rad_s(self) -> np.ndarray:
        """Trimmed lift-rotor speeds at hover (first grid point: 0 m/s forward, 0 m/s vertical)."""
        j = int(np.argmin(np.abs(self.gains.climbs_m_s)))
        return self.gains.u_trim[0, j, :9].copy()

    def step_fn(self, s: SimState, ref: Reference) -> SimState:
        """The pure single step (for ``jax.vmap``/``jax.grad``)."""
        return sim_step(self.params, self.gains, self.config, s, ref)

    def _advance_impl(self, s: SimState, ref: Reference, n_steps: int) -> SimState:
        return advance_steps(self.params, self.gains, self.config, s, ref, n_steps)

    def advance(self, state: SimState, ref: Reference, n_steps: int) -> SimState:
        """Advance ``n_steps`` physics steps of ``dt_s`` under a constant reference (jitted, n_steps static)."""
        return self._advance(state, ref, int(n_steps))

    @staticmethod
    def stack(items):
        """Stack equal pytrees (states or references) along a new leading batch axis."""
        return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *items)

    def _advance_batch_impl(self, states: SimState, refs: Reference, n_steps: int) -> SimState:
        last = lambda t: jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, -1), t)  # noqa: E731
        first = lambda t: jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, -1, 0), t)  # noqa: E731
        return first(self._advance_impl(last(states), last(refs), n_steps))

    def advance_batch(self, states: SimState, refs: Reference, n_steps: int) -> SimState:
        """``advance`` for a batch: ``states`` and ``refs`` carry a leading batch axis of the same length
        (``stack``; a single reference is broadcast). Jitted per (batch size, n_steps). With several JAX
        devices (CPU cores made devices by XLA_FLAGS) and a batch they divide, each device runs a share."""
        if np.ndim(states.step_index) != 1:
            raise ValueError(
                f"advance_batch: states need one leading batch axis (VehicleSim.stack), got step_index of "
                f"shape {np.shape(states.step_index)}"
            )
        n = int(np.shape(states.step_index)[0])
        if np.ndim(refs.yaw_rad) == 0:
            refs = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n, *np.shape(a))), refs)
        elif np.shape(refs.yaw_rad) != (n,):
            raise ValueError(f"advance_batch: {n} states but references for {np.shape(refs.yaw_rad)} vehicles")
        devices = jax.devices()
        if len(devices) > 1 and n % len(devices) == 0:
            sharding = jax.sharding.NamedSharding(jax.sharding.Mesh(np.array(devices), ("batch",)),
                                                  jax.sharding.PartitionSpec("batch"))  # fmt: skip
            states, refs = jax.device_put((states, refs), sharding)
        return self._advance_batch(states, refs, int(n_steps))

    def _advance_observe_impl(self, s: SimState, ref: Reference, n_steps: int) -> tuple[SimState, jnp.ndarray]:
        new = self._advance_impl(s, ref, n_steps)
        return new, self._observe_impl(new)

    def advance_observe(self, state: SimState, ref: Reference, n_steps: int) -> tuple[SimState, Observation]:
        """``advance`` then ``observe`` in one dispatch (the SITL's tick: half the per-call overhead)."""
        new, flat = self._advance_observe(state, ref, int(n_steps))
        return new, self._observation(np.asarray(flat))

    def _make_state(self, pos, yaw, seed, airborne: bool) -> SimState:
        j = int(np.argmin(np.abs(self.gains.climbs_m_s)))
        roll, pitch = self.gains.att_trim[0, j] if airborne else (0.0, 0.0)
        rotor = self.gains.u_trim[0, j, :9] if airborne else np.zeros(9)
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
        return SimState(
            jnp.asarray(0, dtype=jnp.int32),
            veh,
            ctrl_state,
            init_wind(int(seed)),
            f32(self.params.wind_steady_ned),
        )

    def hover_state(self, pos_ned_m, yaw_rad: float, seed: int = 0) -> SimState:
        """Trimmed hover at ``pos_ned_m`` with heading ``yaw_rad``; ``seed`` seeds the turbulence."""
        return self._make_state(np.asarray(pos_ned_m, dtype=float), yaw_rad, seed, airborne=True)

    def ground_state(self, pos_ned_m, yaw_rad: float, seed: int = 0) -> SimState:
        """Resting on the gear at ``pos_ned_m``'s north/east (down is set from the static gear deflection)."""
        g = self.config.gear
        deflection = self.params.mass_kg * self.params.gravity_m_s2 / (4 * g.stiffness_n_m)
        pos = np.asarray(pos_ned_m, dtype=float).copy()
        pos[2] = -(g.height_m - deflection)
        return self._make_state(pos, yaw_rad, seed, airborne=False)

    def _observe_impl(self, s: SimState) -> jnp.ndarray:
        """Everything ``observe`` reads, in one float32 vector (one device-to-host copy per call; the
        step index rides bit-cast, so it stays exact); the layout is ``OBS_SLICES``."""
        x = s.vehicle
        dcm = quat_to_dcm(x.quat_wxyz)
        gear_down = x.pos_ned_m[2] + jnp.sum(self.params.gear_pos_m * dcm[2][None, :], axis=1)
        parts = (
            x.pos_ned_m, dcm @ x.vel_body_m_s, x.vel_body_m_s, x.quat_wxyz, jnp.stack(ctl.quat_to_euler(x.quat_wxyz)),
            x.omega_body_rad_s, specific_force_body(self.params, x, s.wind_ned_m_s), jnp.max(gear_down)[None],
            x.rotor_rad_s, jax.lax.bitcast_convert_type(s.step_index.astype(jnp.int32), jnp.float32)[None],
        )  # fmt: skip
        return jnp.concatenate([jnp.asarray(p, jnp.float32) for p in parts])

    def observe(self, state: SimState) -> Observation:
        """Numpy truth of ``state`` (one vehicle)."""
        return self._observation(np.asarray(self._observe(state)))

    def _observation(self, flat: np.ndarray) -> Observation:
        o = {k: flat[sl].astype(float) for k, sl in OBS_SLICES.items()}
        gear_down_max = float(o["gear_down_max"][0])
        return Observation(
            t_s=int(flat[-1:].view(np.int32)[0]) * self.dt_s,
            pos_ned_m=o["pos"],
            vel_ned_m_s=o["vel_ned"],
            vel_body_m_s=o["vel_body"],
            quat_wxyz=o["quat"],
            euler_rad=o["euler"],
            omega_body_rad_s=o["omega"],
            specific_force_body_m_s2=o["f_spec"],
            on_ground=gear_down_max > 0.0,
            height_agl_m=-gear_down_max,
            rotor_speed_rad_s=o["rotor"],
        )
