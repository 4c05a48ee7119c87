"""Scoring from ground truth: final errors, success, touchdown speed, and the campaign statistics.

Simplifications: the pad is a point (its centre, ``pad_ned_m`` from truth) and the ground is flat at
the pad's height; "at the end" is the first truth sample at which the trial ended (landed and
disarmed, timeout, or crash), so a run replays to the same sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import binomtest

from groundstation.campaign.config import ScoringConfig


@dataclass(frozen=True)
class FinalError:
    xy_m: float  # horizontal distance of the vehicle from the pad centre
    z_m: float  # height of the gear above the pad surface (negative: below it)


def final_error(pos_ned_m: Sequence[float], pad_ned_m: Sequence[float], cfg: ScoringConfig) -> FinalError:
    """Errors of the truth position against the pad, the vehicle's rest height taken out of z."""
    dn, de = pos_ned_m[0] - pad_ned_m[0], pos_ned_m[1] - pad_ned_m[1]
    height_m = (pad_ned_m[2] - pos_ned_m[2]) - cfg.rest_height_m
    return FinalError(xy_m=math.hypot(dn, de), z_m=float(height_m))


def is_success(err: FinalError, cfg: ScoringConfig) -> bool:
    """Within the radius horizontally and the tolerance vertically; the boundary counts as inside."""
    return err.xy_m <= cfg.success_radius_xy_m and abs(err.z_m) <= cfg.success_tol_z_m


def tilt_deg(quat_wxyz: Sequence[float]) -> float:
    """Angle between the body z axis and the vertical (0 level, 180 inverted), deg."""
    w, x, y, z = quat_wxyz
    n2 = w * w + x * x + y * y + z * z
    if n2 <= 0.0:
        raise ValueError(f"quaternion has zero norm: {quat_wxyz}")
    cos_tilt = 1.0 - 2.0 * (x * x + y * y) / n2
    return math.degrees(math.acos(max(-1.0, min(1.0, cos_tilt))))


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (scipy's); (0, 1) when there are no trials.

    The one interval of the project: campaign reports, external-autopilot runs and the BO service.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return (float(ci.low), float(ci.high))


def mean_std(values: Sequence[float | None]) -> dict[str, float | None]:
    """Mean and population std of the finite values, None when there are none."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"mean": None, "std": None, "n": 0}
    return {"mean": float(v.mean()), "std": float(v.std()), "n": int(v.size)}
