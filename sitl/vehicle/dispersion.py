"""Touchdown dispersion: many vehicles descend onto a point in turbulence, batched (``advance_batch``).

Each vehicle starts in trimmed hover ``start_height_m`` above the target, holds the target's north/east
with the baseline controller's position loop and sinks at ``descent_m_s``; every vehicle has its own
turbulence seed. A touchdown is the first read-out (every ``chunk_steps`` physics steps) at which a gear
point touches the ground; at it we record where the vehicle is (horizontal error from the target), how
fast it was sinking at the read-out before (at most ``chunk_steps`` steps before contact, so the gear's
spring has not slowed it yet), and afterwards how high the gear rises again (bounce) while the descent
command stays on.
One case per turbulence intensity; the figures are what a landing-zone sizing needs (p50/p95/max radius,
touchdown sink rate), straight from the vehicle model with no autopilot or camera in the loop.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import jax
import numpy as np

from sitl.vehicle.controller import Reference
from sitl.vehicle.sim import VehicleSim

SETTLE_AFTER_LAST_S = 2.0  # keep stepping this long after the last touchdown (bounce read-out)


@dataclass(frozen=True)
class DispersionCase:
    """One turbulence intensity's outcome over all vehicles (SI units)."""

    sigma_m_s: float
    vehicles: int
    touched_down: int
    radial_error_m: dict  # p50, p95, max over the vehicles that touched down
    sink_rate_at_touchdown_m_s: dict  # mean, max
    bounce_m: dict  # max height the gear rose back above the ground after first contact: p95, max
    within_1_m: float  # share of all vehicles that touched down within 1 m of the target
    sim_s: float
    wall_s: float
    vehicle_steps_per_s: float
    touchdown_ne_m: list = field(repr=False)  # (touched_down, 2) points, for the figure


def _stats(x: np.ndarray, keys: tuple[str, ...]) -> dict:
    if x.size == 0:
        return {k: None for k in keys}
    f = {
        "p50": lambda a: np.percentile(a, 50),
        "p95": lambda a: np.percentile(a, 95),
        "max": np.max,
        "mean": np.mean,
    }
    return {k: float(f[k](x)) for k in keys}


def run_case(
    sigma_m_s: float,
    vehicles: int,
    *,
    start_height_m: float = 10.0,
    descent_m_s: float = 1.0,
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
    seed: int = 0,
    chunk_steps: int = 5,
    config_path=None,
    on_chunk: Callable[[float, float], None] | None = None,
) -> DispersionCase:
    """Fly ``vehicles`` descents at turbulence intensity ``sigma_m_s`` and measure their touchdowns.
    ``on_chunk(t, t_max)`` is called after every read-out with the sim time reached and the time limit.

    Raises ``msgs.config.ConfigError`` (naming the field) for an intensity or wind the config refuses."""
    sim = VehicleSim(
        config_path,
        overrides={
            "wind.turbulence_sigma_m_s": float(sigma_m_s),
            "wind.steady_ned_m_s": [float(w) for w in wind_ned_m_s],
        },
    )
    gear_height = sim.config.gear.height_m
    states = sim.stack(
        [
            sim.hover_state([0.0, 0.0, -(start_height_m + gear_height)], 0.0, seed=seed * 100_003 + i)
            for i in range(vehicles)
        ]
    )
    ref = Reference.make(vel=(0.0, 0.0, descent_m_s), pos_hold=(1.0, 1.0, 0.0), yaw=0.0)
    dt_chunk = chunk_steps * sim.dt_s
    t_max = 2.0 * start_height_m / descent_m_s + 10.0 + SETTLE_AFTER_LAST_S
    down = np.full(vehicles, np.nan)  # sim time of first contact
    ne = np.full((vehicles, 2), np.nan)
    sink = np.full(vehicles, np.nan)
    bounce = np.zeros(vehicles)
    jax.block_until_ready(sim.advance_batch(states, ref, chunk_steps))  # compile outside the timing
    t, wall0 = 0.0, time.perf_counter()
    sink_prev = np.zeros(vehicles)  # vertical speed at the previous read-out
    while t < t_max:
        states = sim.advance_batch(states, ref, chunk_steps)
        t += dt_chunk
        obs = sim.observe_batch(states)
        height = obs.height_agl_m  # (vehicles,) of the lowest gear point
        new = np.isnan(down) & (height <= 0.0)
        down[new] = t
        ne[new] = obs.pos_ned_m[new, :2]
        sink[new] = sink_prev[new]
        sink_prev = obs.vel_ned_m_s[:, 2]
        after = ~np.isnan(down) & ~new
        bounce[after] = np.maximum(bounce[after], height[after])
        if on_chunk is not None:
            on_chunk(t, t_max)
        if not np.isnan(down).any() and t >= np.nanmax(down) + SETTLE_AFTER_LAST_S:
            break
    wall = time.perf_counter() - wall0
    ok = ~np.isnan(down)
    radial = np.hypot(ne[ok, 0], ne[ok, 1])
    return DispersionCase(
        sigma_m_s=float(sigma_m_s),
        vehicles=vehicles,
        touched_down=int(ok.sum()),
        radial_error_m=_stats(radial, ("p50", "p95", "max")),
        sink_rate_at_touchdown_m_s=_stats(sink[ok], ("mean", "max")),
        bounce_m=_stats(bounce[ok], ("p95", "max")),
        within_1_m=float(np.sum(radial <= 1.0) / vehicles),
        sim_s=t,
        wall_s=wall,
        vehicle_steps_per_s=vehicles * round(t / sim.dt_s) / wall,
        touchdown_ne_m=ne[ok].tolist(),
    )


def case_dict(c: DispersionCase) -> dict:
    """JSON-ready summary of a case (without the per-vehicle points)."""
    d = asdict(c)
    d.pop("touchdown_ne_m")
    return d


def plot_cases(cases: list[DispersionCase], path) -> None:
    """Touchdown points per turbulence intensity, with the 1 m circle and the p95 radius."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(3.6 * len(cases), 3.8), squeeze=False)
    lim = max([1.2] + [1.1 * (c.radial_error_m["max"] or 0.0) for c in cases])
    for ax, c in zip(axes[0], cases, strict=True):
        pts = np.asarray(c.touchdown_ne_m).reshape(-1, 2)
        ax.scatter(pts[:, 1], pts[:, 0], s=4, alpha=0.5)
        angle = np.linspace(0, 2 * np.pi, 200)
        ax.plot(np.cos(angle), np.sin(angle), "k--", lw=0.8, label="1 m")
        if c.radial_error_m["p95"] is not None:
            r = c.radial_error_m["p95"]
            ax.plot(r * np.cos(angle), r * np.sin(angle), "r-", lw=0.8, label=f"p95 {r:.2f} m")
        ax.set(xlim=(-lim, lim), ylim=(-lim, lim), aspect="equal", xlabel="east (m)", ylabel="north (m)")
        ax.set_title(f"σ = {c.sigma_m_s:g} m/s: {c.touched_down}/{c.vehicles} down", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Touchdown points, position-held descent in Dryden turbulence", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
