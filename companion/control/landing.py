"""Landing controller: the pad's box in the image -> a NED velocity setpoint. No I/O, no clocks.

Error (the paper's e = b_c - b_o, made metric): the box centre's ray is rotated into NED with the
attitude at the frame's stamp and meets the ground ``height_m`` below, which gives the north/east
offset from the vehicle to the pad; the down error compares the box size with the camera-centre target
box (``target_box_frac`` of the image width): the height scales as 1/size, so
``e_down = h * (1 - size / target_size)`` is how far to descend to reach the hand-over height.
``error_ned_m`` is therefore where the vehicle must move (positive down = descend).

Command: a PID per axis (``companion.control.pid``), the horizontal speed clipped as a vector, the
vertical speed to its climb/descent limits, then a rate limit on the whole command (acceleration
limit). The vehicle only descends while the pad lies inside the alignment cone (horizontal error <=
tan(cone) * height). Below the hand-over height the pad overflows the frame: the final descent then
flies on the rangefinder at a fixed rate, steering to the last good pad estimate in local NED
(vehicle position + measured offset, exponentially averaged over the measurements: the pad does not
move, the box does jitter), so a pad that fills or leaves the frame no longer matters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import ControlConfig
from companion.control.geometry import Intrinsics, ground_offset_ned
from companion.control.pid import PidAxis, clip_norm, rate_limit

Box = tuple[float, float, float, float]


@dataclass(frozen=True)
class BoxError:
    """The metric error of one box measurement."""

    error_ned_m: np.ndarray  # (3,) north, east offset to the pad; down = how far to descend
    aligned: bool  # inside the alignment cone
    overflow: bool  # at or below the hand-over height: box at target size or spanning the frame


def _pid(c) -> PidAxis:
    return PidAxis(c.kp, c.ki, c.kd, c.integral_limit_m_s, c.derivative_tau_s)


class LandingController:
    def __init__(self, cfg: ControlConfig):
        self.cfg = cfg
        self._pid_n, self._pid_e = _pid(cfg.horizontal), _pid(cfg.horizontal)
        self._pid_d = _pid(cfg.vertical)
        self.reset()

    def reset(self) -> None:
        for p in (self._pid_n, self._pid_e, self._pid_d):
            p.reset()
        self.cmd_ned_m_s = np.zeros(3)
        self.pad_estimate_ned_m: np.ndarray | None = None

    # --- measurement ------------------------------------------------------------------------------

    def box_error(
        self, box: Box, k: Intrinsics, q_wxyz: tuple[float, float, float, float], height_m: float
    ) -> BoxError | None:
        """Error for ``box`` (xyxy px) seen at attitude ``q_wxyz`` and ``height_m`` above the ground."""
        if not (math.isfinite(height_m) and height_m > 0):
            raise ValueError(f"box_error: height_m must be positive and finite, got {height_m}")
        x0, y0, x1, y1 = box
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"box_error: box must be x0 < x1, y0 < y1, got {box}")
        offset = ground_offset_ned((x0 + x1) / 2, (y0 + y1) / 2, k, q_wxyz, height_m)
        if offset is None:
            return None
        size = math.sqrt((x1 - x0) * (y1 - y0))
        target = self.cfg.target_box_frac * k.width_px
        e_down = height_m * (1.0 - size / target)
        m = self.cfg.border_margin_px
        spans_x = x0 <= m and x1 >= k.width_px - m
        spans_y = y0 <= m and y1 >= k.height_px - m
        aligned = float(np.linalg.norm(offset)) <= math.tan(math.radians(self.cfg.align_cone_deg)) * height_m
        return BoxError(
            error_ned_m=np.array([offset[0], offset[1], e_down]),
            aligned=aligned,
            overflow=size >= self.cfg.handover_size_ratio * target or spans_x or spans_y,
        )

    # --- commands ---------------------------------------------------------------------------------

    def track(self, err: BoxError, dt_s: float, pos_ned_m: np.ndarray | None = None) -> np.ndarray:
        """Velocity command (NED, m/s) towards the pad; descends only when ``err.aligned``."""
        c = self.cfg
        if pos_ned_m is not None:
            pad = np.asarray(pos_ned_m, dtype=float)[:2] + err.error_ned_m[:2]
            a = c.pad_estimate_alpha
            prev = self.pad_estimate_ned_m
            self.pad_estimate_ned_m = pad if prev is None else (1 - a) * prev + a * pad
        horiz = self._horizontal(err.error_ned_m[:2], dt_s)
        v_down = self._pid_d.update(
            float(err.error_ned_m[2]), dt_s, out_limit=max(c.max_descent_speed_m_s, c.max_climb_speed_m_s)
        )
        if not err.aligned:
            v_down = min(v_down, 0.0)
        return self._limit(np.array([horiz[0], horiz[1], v_down]), dt_s)

    def final(self, dt_s: float, pos_ned_m: np.ndarray | None, range_m: float | None) -> np.ndarray:
        """Final descent on the rangefinder: ``final_descent_speed_m_s``, slowing linearly to
        ``touchdown_speed_m_s`` below ``flare_range_m``, steering to the last pad estimate (if any)."""
        c = self.cfg
        if pos_ned_m is None or self.pad_estimate_ned_m is None:
            horiz = np.zeros(2)
        else:
            horiz = self._horizontal(self.pad_estimate_ned_m - np.asarray(pos_ned_m, dtype=float)[:2], dt_s)
        v_down = c.final_descent_speed_m_s
        if range_m is not None and c.flare_range_m > 0 and range_m < c.flare_range_m:
            frac = max(range_m, 0.0) / c.flare_range_m
            v_down = c.touchdown_speed_m_s + frac * (c.final_descent_speed_m_s - c.touchdown_speed_m_s)
        return self._limit(np.array([horiz[0], horiz[1], v_down]), dt_s)

    def coast(self, cmd_ned_m_s: np.ndarray, dt_s: float) -> np.ndarray:
        """Keep commanding ``cmd_ned_m_s`` (the last fix's command) between fixes, within the limits;
        the PIDs are left as they are for the next fix."""
        return self._limit(np.asarray(cmd_ned_m_s, dtype=float), dt_s)

    def hold(self, dt_s: float, climb_m_s: float = 0.0) -> np.ndarray:
        """Stop (rate-limited) and optionally climb at ``climb_m_s``; integrators are cleared."""
        for p in (self._pid_n, self._pid_e, self._pid_d):
            p.reset()
        return self._limit(np.array([0.0, 0.0, -climb_m_s]), dt_s)

    def _horizontal(self, err_ne: np.ndarray, dt_s: float) -> np.ndarray:
        lim = self.cfg.max_horizontal_speed_m_s
        v = np.array(
            [self._pid_n.update(float(err_ne[0]), dt_s, lim), self._pid_e.update(float(err_ne[1]), dt_s, lim)]
        )
        return clip_norm(v, lim)

    def _limit(self, cmd: np.ndarray, dt_s: float) -> np.ndarray:
        c = self.cfg
        cmd = np.concatenate(
            [
                clip_norm(cmd[:2], c.max_horizontal_speed_m_s),
                [np.clip(cmd[2], -c.max_climb_speed_m_s, c.max_descent_speed_m_s)],
            ]
        )
        self.cmd_ned_m_s = rate_limit(self.cmd_ned_m_s, cmd, c.max_accel_m_s2, dt_s)
        return self.cmd_ned_m_s.copy()
