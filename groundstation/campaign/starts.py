"""Trial starts drawn from the campaign seed alone.

Trial i draws from its own generator seeded with ``(seed, i)``: the same seed gives the same starts
for any model, any number of workers and any number of trials (the first k starts of a longer
campaign are the starts of the shorter one). Each trial also gets its own simulator seed (wind,
turbulence, sensor noise) from the same stream, so a trial replays alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from groundstation.campaign.config import StartConfig

_SIM_SEED_MAX = 2**31 - 1


@dataclass(frozen=True)
class TrialStart:
    """One trial's scenario. ``start_ned_m`` is relative to the pad centre (down negative = above)."""

    index: int
    start_ned_m: tuple[float, float, float]
    yaw_deg: float
    sim_seed: int


def trial_start(seed: int, index: int, cfg: StartConfig) -> TrialStart:
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be >= 0, got seed={seed}, index={index}")
    rng = np.random.default_rng([seed, index])
    north, east = rng.uniform(-cfg.half_range_xy_m, cfg.half_range_xy_m, size=2)
    height = rng.uniform(cfg.height_min_m, cfg.height_max_m)
    yaw = cfg.yaw_deg + rng.uniform(-cfg.yaw_half_range_deg, cfg.yaw_half_range_deg)
    yaw = (yaw + 180.0) % 360.0 - 180.0
    sim_seed = int(rng.integers(0, _SIM_SEED_MAX))
    return TrialStart(index, (float(north), float(east), float(-height)), float(yaw), sim_seed)


def trial_starts(seed: int, n_trials: int, cfg: StartConfig) -> list[TrialStart]:
    """The first ``n_trials`` starts of the campaign ``seed``."""
    return [trial_start(seed, i, cfg) for i in range(n_trials)]
