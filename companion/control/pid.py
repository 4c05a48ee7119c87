"""One PID axis with anti-windup and a filtered derivative, and the command limiters.

Anti-windup is twofold: the integral term is clamped to ``integral_limit`` and it stops integrating
while the output is saturated in the direction of the error (conditional integration). The
derivative acts on the error through a first-order low-pass filter (time constant ``derivative_tau_s``)
and is zero on the first update, so a new target causes no derivative kick.
"""

from __future__ import annotations

import math

import numpy as np


class PidAxis:
    def __init__(self, kp: float, ki: float, kd: float, integral_limit: float, derivative_tau_s: float):
        if min(kp, ki, kd, integral_limit) < 0 or derivative_tau_s <= 0:
            raise ValueError(
                f"PidAxis: gains and integral_limit must be >= 0 and derivative_tau_s > 0, got "
                f"kp={kp}, ki={ki}, kd={kd}, integral_limit={integral_limit}, tau={derivative_tau_s}"
            )
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral_limit = integral_limit
        self.tau_s = derivative_tau_s
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0  # the I term's contribution to the output (already times ki)
        self.d_filtered = 0.0
        self._prev_error: float | None = None

    def update(self, error: float, dt_s: float, out_limit: float = math.inf) -> float:
        """Output for ``error`` after ``dt_s`` seconds, clipped to ``±out_limit``."""
        if not math.isfinite(error) or dt_s <= 0:
            raise ValueError(f"PidAxis.update: need a finite error and dt_s > 0, got {error}, {dt_s}")
        if self._prev_error is not None:
            raw_d = (error - self._prev_error) / dt_s
            self.d_filtered += (raw_d - self.d_filtered) * dt_s / (self.tau_s + dt_s)
        self._prev_error = error
        unsat = self.kp * error + self.integral + self.kd * self.d_filtered
        saturated_same_way = abs(unsat) >= out_limit and np.sign(unsat) == np.sign(error)
        if not saturated_same_way:
            lim = self.integral_limit
            self.integral = float(np.clip(self.integral + self.ki * error * dt_s, -lim, lim))
        out = self.kp * error + self.integral + self.kd * self.d_filtered
        return float(np.clip(out, -out_limit, out_limit))


def clip_norm(v: np.ndarray, max_norm: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= max_norm else v * (max_norm / n)


def rate_limit(prev: np.ndarray, target: np.ndarray, max_rate: float, dt_s: float) -> np.ndarray:
    """Move from ``prev`` towards ``target`` by at most ``max_rate * dt_s`` (vector norm)."""
    return prev + clip_norm(target - prev, max_rate * dt_s)
