"""Wind: a steady component plus seeded Dryden-like turbulence (MIL-F-8785C low-altitude scales).

Simplified relative to the Dryden spectra: each gust component is a first-order Gauss-Markov process
(exact for the longitudinal Dryden component; the lateral and vertical ones are second order in the
standard), expressed in NED axes rather than mean-wind axes, advanced once per physics step with a
speed floor of 1 m/s so the gust field still evolves in hover. Rotational gusts are not modelled.
With ``turbulence_sigma_m_s == 0`` (the default) the turbulence code is not even traced.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from sitl.vehicle.params import FT_M, VehicleParams


class WindState(NamedTuple):
    key: jnp.ndarray  # (2,) uint32 PRNG key; the turbulence seed is part of the simulation state
    gust_ned_m_s: jnp.ndarray  # (3,) current turbulence velocity


def init_wind(seed: int) -> WindState:
    return WindState(jax.random.PRNGKey(seed), jnp.zeros(3, dtype=jnp.float32))


def dryden_scales(p: VehicleParams, height_m):
    """Length scales (m) and intensities (m/s) of the horizontal and vertical gusts at ``height_m``."""
    h_ft = jnp.clip(height_m, 3.0, 300.0) / FT_M
    denom = 0.177 + 0.000823 * h_ft
    l_w = jnp.maximum(h_ft * FT_M, p.turb_min_length_m)
    l_u = jnp.maximum(h_ft / denom**1.2 * FT_M, p.turb_min_length_m)
    sigma_w = p.turb_sigma_m_s
    sigma_u = sigma_w / denom**0.4
    return jnp.stack([l_u, l_u, l_w]), jnp.stack(
        [sigma_u, sigma_u, jnp.broadcast_to(sigma_w, jnp.shape(l_u))]
    )


def _gust_noise(key, batch: tuple[int, ...]):
    """Split each vehicle's key (key array (2, *batch)) and draw its 3 gust innovations:
    (new keys (2, *batch), noise (3, *batch)); for one vehicle exactly ``split`` then ``normal``."""

    def one(k):
        new, sub = jax.random.split(k)
        return new, jax.random.normal(sub, (3,), dtype=jnp.float32)

    new, noise = jax.vmap(one, in_axes=1, out_axes=1)(jnp.reshape(key, (2, -1)))
    return jnp.reshape(new, key.shape), jnp.reshape(noise, (3, *batch))


def advance_wind(p: VehicleParams, ws: WindState, height_m, airspeed_m_s, dt: float):
    """Step the gusts by ``dt``; returns (new state, total wind NED in m/s). Shapes follow ``height_m``
    (a scalar for one vehicle, (n,) for a batch-last batch: the wind is then (3, n))."""
    batch = jnp.shape(height_m)
    steady = jnp.broadcast_to(
        jnp.reshape(jnp.asarray(p.wind_steady_ned, jnp.float32), (3,) + (1,) * len(batch)), (3, *batch)
    )
    if p.turb_sigma_m_s == 0.0:
        return ws, steady
    length, sigma = dryden_scales(p, height_m)
    decay = jnp.exp(-jnp.maximum(airspeed_m_s, 1.0) * dt / length)
    key, noise = _gust_noise(ws.key, batch)
    gust = decay * ws.gust_ned_m_s + sigma * jnp.sqrt(1.0 - decay * decay) * noise
    return WindState(key, gust), steady + gust
