"""Watching one trial's truth stream: when it ends, how, and what the vehicle did.

``TrialMonitor.update`` is fed every ``SimTruth`` sample of the trial in order and returns an
``Outcome`` once the trial is over. It is pure (no I/O), so the end-of-trial rules are tested alone.
Touchdown is the first sample whose gear height above the pad is within ``contact_margin_m``; its
speed is the larger of that sample's and the previous sample's speed, because truth comes at a
finite rate and the sample after contact has already been slowed by the gear.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

from groundstation.campaign.config import ScoringConfig
from groundstation.campaign.scoring import tilt_deg
from msgs import SimTruth


class Outcome(StrEnum):
    LANDED = "landed"  # landed and disarmed
    TIMEOUT = "timeout"  # sim-time limit reached
    CRASHED = "crashed"  # hard touchdown or loss of control
    CHILD_EXITED = "child_exited"  # the SITL or the companion died
    HUNG = "hung"  # sim time stopped advancing (a child stopped answering)
    ERROR = "error"  # a reset or command was refused or never answered


CSV_HEADER = (
    "t_trial_s,pos_n_m,pos_e_m,pos_d_m,vel_n_m_s,vel_e_m_s,vel_d_m_s,qw,qx,qy,qz,landed,armed,mode,frame_seq"
)


def csv_row(s: SimTruth, t_trial_s: float) -> str:
    vals = [t_trial_s, *s.pos_ned_m, *s.vel_ned_m_s, *s.quat_wxyz]
    nums = ",".join(repr(float(v)) for v in vals)
    seq = "" if s.frame_seq is None else str(s.frame_seq)
    return f"{nums},{int(s.landed)},{int(s.armed)},{s.mode},{seq}"


@dataclass
class TrialMonitor:
    scoring: ScoringConfig
    timeout_sim_s: float
    t0_s: float | None = None
    last: SimTruth | None = None
    touchdown_speed_m_s: float | None = None
    max_tilt_deg: float = 0.0
    rows: list[str] = field(default_factory=list)
    reason: str | None = None

    @property
    def duration_s(self) -> float:
        if self.t0_s is None or self.last is None:
            return 0.0
        return self.trial_time_s(self.last)

    def trial_time_s(self, s: SimTruth) -> float:
        """Sim time since the trial began, rounded to 1 us so that it does not depend on when the
        trial began (the SITL's clock is a float sum of steps)."""
        assert self.t0_s is not None
        return round(s.t_s - self.t0_s, 6)

    def _height_m(self, s: SimTruth) -> float:
        return (s.pad_ned_m[2] - s.pos_ned_m[2]) - self.scoring.rest_height_m

    def update(self, s: SimTruth) -> Outcome | None:
        """Take the next truth sample; the trial's outcome once it has ended, else None."""
        prev = self.last
        if self.t0_s is None:
            self.t0_s = s.t_s
        self.last = s
        t_trial_s = self.trial_time_s(s)
        self.rows.append(csv_row(s, t_trial_s))
        tilt = tilt_deg(s.quat_wxyz)
        self.max_tilt_deg = max(self.max_tilt_deg, tilt)
        if self.touchdown_speed_m_s is None and self._height_m(s) <= self.scoring.contact_margin_m:
            speeds = [math.hypot(*s.vel_ned_m_s)] + ([math.hypot(*prev.vel_ned_m_s)] if prev else [])
            self.touchdown_speed_m_s = max(speeds)
        if tilt > self.scoring.crash_tilt_deg:
            self.reason = f"tilt {tilt:.0f} deg exceeds {self.scoring.crash_tilt_deg:.0f} deg"
            return Outcome.CRASHED
        if self.touchdown_speed_m_s is not None and self.touchdown_speed_m_s > self.scoring.crash_speed_m_s:
            self.reason = f"touchdown at {self.touchdown_speed_m_s:.2f} m/s exceeds {self.scoring.crash_speed_m_s:.2f} m/s"
            return Outcome.CRASHED
        if s.landed and not s.armed:
            return Outcome.LANDED
        if t_trial_s >= self.timeout_sim_s:
            self.reason = f"not landed and disarmed after {self.timeout_sim_s:.0f} s of sim time"
            return Outcome.TIMEOUT
        return None
