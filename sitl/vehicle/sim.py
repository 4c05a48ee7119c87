"""``VehicleSim``: the pure simulator of model.py behind ``jax.jit``, for the SITL and the analyses.

``VehicleSim()`` loads ``configs/vehicle.yaml`` and builds the ``VehicleModel``; its methods are the
model.py functions with the model bound and jitted. The SITL calls ``advance_observe(state, ref, n_steps)``
once per tick. Analyses run many vehicles with ``advance_batch`` on states stacked along a leading axis
(``stack``): the same functions run on the batch laid out batch-last (forces.py says why), split over the
CPU devices if the process has several (``XLA_FLAGS=--xla_force_host_platform_device_count=N``).
``jax.vmap`` of ``advance`` gives the same numbers at 2.4x the cost. JAX's persistent compilation cache is
enabled and designed gains are cached on disk, so a fresh process starts fast.

Observations reach the host in one device-to-host copy: the jitted function returns every ``Observation``
leaf bit for bit as 4-byte words in one uint32 vector, which the host cuts back into the fields by their
shapes and dtypes (taken from ``jax.eval_shape`` of ``observe``, so there is no layout to keep in sync).
"""

from __future__ import annotations

import math
from functools import partial
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from sitl.vehicle import model as m
from sitl.vehicle.config import load_vehicle_config
from sitl.vehicle.controller import Reference
from sitl.vehicle.model import Observation, SimState


def _as_words(tree) -> jnp.ndarray:
    """Every leaf of ``tree`` (one vehicle; float32 or int32) as its 4-byte words, concatenated: one uint32
    vector, so the lot crosses to the host in one copy (a byte vector measured ~20 us slower per call)."""
    return jnp.concatenate(
        [jax.lax.bitcast_convert_type(a, jnp.uint32).reshape(-1) for a in jax.tree.leaves(tree)]
    )


class _HostLayout:
    """Cuts ``_as_words`` of an ``Observation`` back into its fields on the host: float64 arrays and Python
    scalars (arrays gain a leading axis for a batch); each field is a slice of the word vector."""

    def __init__(self, template: Observation):
        self._fields, start = [], 0
        for name, leaf in zip(Observation._fields, template, strict=True):
            if leaf.dtype not in (np.float32, np.int32):
                raise TypeError(f"Observation.{name}: {leaf.dtype} does not cross as a 4-byte word")
            size = math.prod(leaf.shape)
            self._fields.append((start, start + size, leaf.shape, leaf.dtype == np.int32))
            start += size

    def read(self, raw: np.ndarray) -> Observation:
        """``raw``: (n_words,) for one vehicle, or (n, n_words) for a batch along a leading axis."""
        floats, ints = raw.view(np.float32).astype(float), raw.view(np.int32)
        batch, out = raw.shape[:-1], []
        for start, stop, shape, is_int in self._fields:
            src = ints if is_int else floats
            if not shape and not batch:
                out.append(int(src[start]) if is_int else float(src[start]))
            else:
                v = src[..., start:stop].reshape(batch + shape)
                out.append(v.copy() if is_int else v)
        return Observation(*out)


class VehicleSim:
    """Loads ``configs/vehicle.yaml`` (with dotted ``overrides``) and builds the model (``self.model``)."""

    def __init__(self, config_path: str | Path | None = None, overrides: dict[str, Any] | None = None):
        m.enable_compilation_cache()
        self.config = load_vehicle_config(config_path, overrides)
        self.model = m.make_model(self.config)
        model = self.model
        self._advance = jax.jit(partial(m.advance, model), static_argnums=2)
        self._advance_batch = jax.jit(partial(_advance_batch_last, model), static_argnums=2)
        self._observe = jax.jit(partial(_observe_words, model))
        self._observe_batch = jax.jit(jax.vmap(partial(_observe_words, model)))
        self._advance_observe = jax.jit(partial(_advance_observe_words, model), static_argnums=2)
        template = jax.eval_shape(partial(m.observe, model), m.hover_state(model, np.zeros(3), 0.0))
        self._host = _HostLayout(template)

    @property
    def dt_s(self) -> float:
        return self.model.dt_s

    @property
    def params(self):
        return self.model.params

    @property
    def gains(self):
        return self.model.gains

    @property
    def hover_rotor_speed_rad_s(self) -> np.ndarray:
        """Trimmed lift-rotor speeds at hover (``model.hover_rotor_speed_rad_s``)."""
        return m.hover_rotor_speed_rad_s(self.model)

    def hover_state(self, pos_ned_m, yaw_rad: float, seed: int = 0) -> SimState:
        """Trimmed hover at ``pos_ned_m`` with heading ``yaw_rad``; ``seed`` seeds the turbulence."""
        return m.hover_state(self.model, pos_ned_m, yaw_rad, seed)

    def ground_state(self, pos_ned_m, yaw_rad: float, seed: int = 0) -> SimState:
        """Resting on the gear at ``pos_ned_m``'s north/east (down is set from the static gear deflection)."""
        return m.ground_state(self.model, pos_ned_m, yaw_rad, seed)

    def advance(self, state: SimState, ref: Reference, n_steps: int) -> SimState:
        """Advance ``n_steps`` physics steps of ``dt_s`` under a constant reference (jitted, n_steps static)."""
        return self._advance(state, ref, int(n_steps))

    def observe(self, state: SimState) -> Observation:
        """The truth of ``state`` (one vehicle) on the host."""
        return self._host.read(np.asarray(self._observe(state)))

    def advance_observe(self, state: SimState, ref: Reference, n_steps: int) -> tuple[SimState, Observation]:
        """``advance`` then ``observe`` in one dispatch (the SITL's tick: half the per-call overhead)."""
        new, raw = self._advance_observe(state, ref, int(n_steps))
        return new, self._host.read(np.asarray(raw))

    @staticmethod
    def stack(items):
        """Stack equal pytrees (states or references) along a new leading batch axis."""
        return jax.tree_util.tree_map(lambda *a: jnp.stack(a), *items)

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
            raise ValueError(
                f"advance_batch: {n} states but references for {np.shape(refs.yaw_rad)} vehicles"
            )
        devices = jax.devices()
        if len(devices) > 1 and n % len(devices) == 0:
            sharding = jax.sharding.NamedSharding(jax.sharding.Mesh(np.array(devices), ("batch",)),
                                                  jax.sharding.PartitionSpec("batch"))  # fmt: skip
            states, refs = jax.device_put((states, refs), sharding)
        return self._advance_batch(states, refs, int(n_steps))

    def observe_batch(self, states: SimState) -> Observation:
        """The truth of a batch (leading axis, as ``advance_batch`` returns it) on the host: every field
        gains that leading axis."""
        return self._host.read(np.asarray(self._observe_batch(states)))


def _observe_words(model: m.VehicleModel, s: SimState) -> jnp.ndarray:
    return _as_words(m.observe(model, s))


def _advance_observe_words(model: m.VehicleModel, s: SimState, ref: Reference, n_steps: int):
    new = m.advance(model, s, ref, n_steps)
    return new, _observe_words(model, new)


def _advance_batch_last(model: m.VehicleModel, states: SimState, refs: Reference, n_steps: int) -> SimState:
    """``advance`` of a leading-axis batch, run batch-last (the layout the step functions are fast in)."""
    last = lambda t: jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, -1), t)  # noqa: E731
    first = lambda t: jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, -1, 0), t)  # noqa: E731
    return first(m.advance(model, last(states), last(refs), n_steps))
