"""Land detector, debounced like PX4's multicopter land detector.

Simplified: PX4 infers ground contact from low thrust and no vertical motion; here the vehicle model
reports gear contact directly, and "landed" additionally needs low vertical, horizontal and rotation
speeds held for LNDMC_TRIG_TIME. Leaving the ground clears "landed" at once (take-off must not wait).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from msgs.lockstep import elapsed_s
from sitl.autopilot.params import ParamStore


class LandedState(IntEnum):
    """MAV_LANDED_STATE values, as EXTENDED_SYS_STATE reports them."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True)
class VehicleView:
    """What the autopilot knows of the vehicle at sim time ``t_s`` (local NED, SI)."""

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    yaw_rad: float
    omega_body_rad_s: np.ndarray
    on_ground: bool
    height_agl_m: float


class LandDetector:
    def __init__(self, landed: bool = True) -> None:
        self.landed = landed
        self._candidate_since_s: float | None = None

    def reset(self, landed: bool) -> None:
        self.landed = landed
        self._candidate_since_s = None

    def update(self, view: VehicleView, params: ParamStore) -> bool:
        """Advance with one observation; returns the debounced landed flag."""
        if not view.on_ground:
            self.landed = False
            self._candidate_since_s = None
            return False
        still = (
            abs(float(view.vel_ned_m_s[2])) < params["LNDMC_Z_VEL_MAX"]
            and float(np.hypot(view.vel_ned_m_s[0], view.vel_ned_m_s[1])) < params["LNDMC_XY_VEL_MAX"]
            and float(np.linalg.norm(view.omega_body_rad_s)) < math.radians(params["LNDMC_ROT_MAX"])
        )
        if not still:
            self._candidate_since_s = None
            return self.landed
        if self._candidate_since_s is None:
            self._candidate_since_s = view.t_s
        if elapsed_s(view.t_s, self._candidate_since_s) >= params["LNDMC_TRIG_TIME"]:
            self.landed = True
        return self.landed
