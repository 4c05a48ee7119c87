"""The PX4-like autopilot: mode machine, arming, failsafes, and the control target per mode.

Pure and clock-agnostic: every call carries the sim time (through ``VehicleView.t_s``), so the same
code runs on the wall clock (realtime) or on sim time (lockstep). Not thread-safe: the process wraps it
in one lock. ``step(view)`` runs once per control tick and returns a ``ControlTarget`` (numpy), which the
process converts to the vehicle controller's ``Reference``.

Simplifications (and why): no RC, so POSCTL holds position; on the ground in a non-climbing mode the
rotors idle at zero command (the gear carries the weight, the controller has nothing useful to do);
home is the local NED origin (DESIGN.md: origin at home); offboard position setpoints are flown as a
velocity-limited approach (P gain MPC_XY_P) rather than PX4's full trajectory generator. PX4's
preflight refusals and its drifting altitude estimate are options (``sitl/autopilot/health.py``).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from enum import Enum, IntEnum

import numpy as np

from msgs.lockstep import elapsed_s
from sitl.autopilot.health import ARM_DENIED_HEALTH, PreflightHealth
from sitl.autopilot.land_detector import LandDetector, LandedState, VehicleView
from sitl.autopilot.modes import FlightMode
from sitl.autopilot.params import OffboardLossAction, ParamStore

log = logging.getLogger(__name__)

TAKEOFF_DONE_TOL_M = 0.5
MAX_POSITION_SETPOINT_M = 1.0e5  # a local position further than this is refused as absurd


class Result(IntEnum):
    """MAV_RESULT values returned by commands."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4


class SetpointKind(Enum):
    VEL_NED = "vel_ned"
    VEL_BODY = "vel_body"  # forward/right/down in the heading frame (MAV_FRAME_BODY_NED)
    POS_NED = "pos_ned"


@dataclass(frozen=True)
class OffboardSetpoint:
    """One decoded SET_POSITION_TARGET_LOCAL_NED. NaN yaw / yaw rate mean "not set"."""

    kind: SetpointKind
    vec: tuple[float, float, float]  # m/s (velocity kinds) or m (position)
    yaw_rad: float = math.nan
    yaw_rate_rad_s: float = math.nan

    def is_valid(self) -> bool:
        if not all(math.isfinite(v) for v in self.vec):
            return False
        if self.kind is SetpointKind.POS_NED and max(abs(v) for v in self.vec) > MAX_POSITION_SETPOINT_M:
            return False
        return not (math.isinf(self.yaw_rad) or math.isinf(self.yaw_rate_rad_s))


@dataclass(frozen=True)
class ControlTarget:
    """Numpy mirror of ``sitl.vehicle.Reference`` (same fields and meaning)."""

    vel_ned_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pos_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pos_hold: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0
    yaw_hold: float = 1.0
    motors_on: float = 0.0


OFF = ControlTarget()


def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit or n == 0.0 else v * (limit / n)


class Autopilot:
    def __init__(self, params: ParamStore) -> None:
        self.params = params
        self.armed = False
        self.mode = FlightMode.HOLD
        self.land_detector = LandDetector(landed=True)
        self.health = PreflightHealth(params)
        self._latched_pos = np.zeros(3)
        self._latched_yaw = 0.0
        self._takeoff_target_d_m = 0.0
        self._takeoff_start_s = 0.0
        self._takeoff_start_d_m = 0.0
        self._armed_at_s = 0.0
        self._flew_since_arm = False
        self._landed_since_s: float | None = None
        self._setpoint: OffboardSetpoint | None = None
        self._setpoint_t_s = -math.inf
        self.counters = {"setpoints": 0, "setpoints_rejected": 0, "offboard_failsafes": 0}

    # ---- state queries -------------------------------------------------------------------------
    @property
    def landed(self) -> bool:
        return self.land_detector.landed

    def landed_state(self) -> LandedState:
        if self.landed:
            return LandedState.ON_GROUND
        if self.mode is FlightMode.TAKEOFF:
            return LandedState.TAKEOFF
        if self.mode is FlightMode.LAND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    def offboard_stream_ok(self, t_s: float) -> bool:
        return (
            self._setpoint is not None and elapsed_s(t_s, self._setpoint_t_s) <= self.params["COM_OF_LOSS_T"]
        )

    # ---- scenario resets (sim control) --------------------------------------------------------
    def reset_hover(self, view: VehicleView) -> None:
        """Armed, in Hold, latched where the vehicle is (a reset to a hovering start)."""
        self.armed, self._flew_since_arm, self._armed_at_s = True, True, view.t_s
        self.land_detector.reset(landed=False)
        self.health.rewind()
        self._setpoint, self._setpoint_t_s = None, -math.inf
        self._enter(FlightMode.HOLD, view)

    def reset_ground(self, view: VehicleView) -> None:
        self.armed, self._flew_since_arm = False, False
        self.land_detector.reset(landed=True)
        self.health.rewind()
        self._setpoint, self._setpoint_t_s = None, -math.inf
        self._enter(FlightMode.HOLD, view)

    # ---- commands ----------------------------------------------------------------------------
    def arm(self, view: VehicleView, force: bool = False) -> tuple[Result, str]:
        if self.armed:
            return Result.ACCEPTED, "already armed"
        if not self.landed and not force:
            return Result.DENIED, "arming in the air refused"
        if self.mode is FlightMode.OFFBOARD and not self.offboard_stream_ok(view.t_s):
            return Result.TEMPORARILY_REJECTED, ARM_DENIED_HEALTH  # PX4: OFFBOARD's mode check fails
        failures = self.health.failures(view.t_s)
        if failures and not force:
            log.info("arming refused at t=%.2f s: %s", view.t_s, "; ".join(failures))
            return Result.TEMPORARILY_REJECTED, ARM_DENIED_HEALTH
        self.armed, self._flew_since_arm, self._armed_at_s = True, False, view.t_s
        self._landed_since_s = None
        if self.mode in (FlightMode.LAND, FlightMode.TAKEOFF):
            self._enter(FlightMode.HOLD, view)
        log.info("armed at t=%.2f s", view.t_s)
        return Result.ACCEPTED, "armed"

    def disarm(self, view: VehicleView, force: bool = False, reason: str = "command") -> tuple[Result, str]:
        if not self.armed:
            return Result.ACCEPTED, "already disarmed"
        if not self.landed and not force:
            return Result.DENIED, "disarming in the air refused (use force)"
        self.armed = False
        log.info("disarmed at t=%.2f s (%s)", view.t_s, reason)
        return Result.ACCEPTED, "disarmed"

    def set_mode(self, mode: FlightMode, view: VehicleView) -> tuple[Result, str]:
        if mode is self.mode:
            return Result.ACCEPTED, "already in mode"
        if mode is FlightMode.OFFBOARD and not self.offboard_stream_ok(view.t_s):
            return Result.TEMPORARILY_REJECTED, "no offboard setpoint stream"
        if mode is FlightMode.TAKEOFF:
            return self.takeoff(view, None)
        if mode is FlightMode.LAND:
            return self.land(view)
        self._enter(mode, view)
        return Result.ACCEPTED, mode.label

    def takeoff(self, view: VehicleView, alt_m: float | None) -> tuple[Result, str]:
        if not self.armed:
            return Result.TEMPORARILY_REJECTED, "takeoff refused: disarmed"
        alt = self.params["MIS_TAKEOFF_ALT"] if alt_m is None or not math.isfinite(alt_m) else alt_m
        if not 1.0 <= alt <= 1000.0:
            return Result.DENIED, f"takeoff altitude {alt} m outside [1, 1000]"
        self._enter(FlightMode.TAKEOFF, view)
        self._takeoff_target_d_m = min(-alt, float(view.pos_ned_m[2]))
        self._takeoff_start_s, self._takeoff_start_d_m = view.t_s, float(view.pos_ned_m[2])
        return Result.ACCEPTED, f"takeoff to {alt:.1f} m"

    def land(self, view: VehicleView) -> tuple[Result, str]:
        if not self.armed:
            return Result.TEMPORARILY_REJECTED, "land refused: disarmed"
        self._enter(FlightMode.LAND, view)
        return Result.ACCEPTED, "landing"

    def offboard_setpoint(self, sp: OffboardSetpoint, t_s: float) -> bool:
        """Take a setpoint received at ``t_s``; returns False (and counts it) when it is invalid."""
        if not sp.is_valid():
            self.counters["setpoints_rejected"] += 1
            return False
        self._setpoint, self._setpoint_t_s = sp, t_s
        self.counters["setpoints"] += 1
        return True

    # ---- the control tick --------------------------------------------------------------------
    def step(self, view: VehicleView) -> ControlTarget:
        was_landed = self.landed
        landed = self.land_detector.update(view, self.params)
        if not landed:
            self._flew_since_arm = self._flew_since_arm or self.armed
        if landed and not was_landed:
            self._landed_since_s = view.t_s
            log.info("landed at t=%.2f s", view.t_s)
        self._auto_disarm(view)
        self.health.advance(view.t_s, airborne=not landed)
        self._failsafes(view)
        if not self.armed:
            return OFF
        return self._target(view)

    def _auto_disarm(self, view: VehicleView) -> None:
        if not self.armed or not self.landed:
            return
        if self._flew_since_arm:
            delay = self.params["COM_DISARM_LAND"]
            since = self._landed_since_s if self._landed_since_s is not None else view.t_s
            if delay >= 0 and elapsed_s(view.t_s, since) >= delay:
                self.disarm(view, reason="auto-disarm after landing")
                self.health.on_auto_disarm(view.t_s)
        else:
            delay = self.params["COM_DISARM_PRFLT"]
            if delay >= 0 and elapsed_s(view.t_s, self._armed_at_s) >= delay:
                self.disarm(view, reason="auto-disarm: no takeoff after arming")

    def _failsafes(self, view: VehicleView) -> None:
        if self.mode is FlightMode.OFFBOARD and not self.offboard_stream_ok(view.t_s):
            self.counters["offboard_failsafes"] += 1
            action = int(self.params["COM_OBL_RC_ACT"])
            nxt = FlightMode.LAND if action == OffboardLossAction.LAND else FlightMode.HOLD
            log.warning(
                "offboard setpoints lost for > %.2f s: failsafe %s", self.params["COM_OF_LOSS_T"], nxt.label
            )
            if nxt is FlightMode.LAND and self.armed:
                self.land(view)
            else:
                self._enter(FlightMode.HOLD, view)
        if (
            self.mode is FlightMode.TAKEOFF
            and abs(view.pos_ned_m[2] - self._takeoff_target_d_m) < TAKEOFF_DONE_TOL_M
        ):
            self._latched_pos = np.array([*self._latched_pos[:2], self._takeoff_target_d_m])
            self.mode = FlightMode.HOLD
            log.info("takeoff complete at t=%.2f s: hold", view.t_s)

    def _enter(self, mode: FlightMode, view: VehicleView) -> None:
        if mode is not self.mode:
            log.info("mode %s -> %s at t=%.2f s", self.mode.label, mode.label, view.t_s)
        self.mode = mode
        self._latched_pos = np.array(view.pos_ned_m, dtype=float)
        self._latched_yaw = float(view.yaw_rad)

    def _target(self, view: VehicleView) -> ControlTarget:
        on_ground_idle = self.landed and self.mode in (
            FlightMode.HOLD,
            FlightMode.POSCTL,
            FlightMode.READY,
            FlightMode.LAND,
        )
        if on_ground_idle:
            return OFF
        if self.mode is FlightMode.TAKEOFF:
            return self._takeoff_target(view)
        if self.mode is FlightMode.LAND:
            return self._land_target(view)
        if self.mode is FlightMode.OFFBOARD and self._setpoint is not None:
            return self._offboard_target(view, self._setpoint)
        return ControlTarget(
            np.zeros(3), self._latched_pos.copy(), np.ones(3), self._latched_yaw, 0.0, 1.0, 1.0
        )

    def _takeoff_target(self, view: VehicleView) -> ControlTarget:
        speed = self.params["MPC_TKO_SPEED"]
        carrot_d = max(
            self._takeoff_target_d_m,
            self._takeoff_start_d_m - speed * elapsed_s(view.t_s, self._takeoff_start_s),
        )
        climbing = carrot_d > self._takeoff_target_d_m
        pos = np.array([self._latched_pos[0], self._latched_pos[1], carrot_d])
        vel = np.array([0.0, 0.0, -speed if climbing else 0.0])
        return ControlTarget(vel, pos, np.ones(3), self._latched_yaw, 0.0, 1.0, 1.0)

    def _land_target(self, view: VehicleView) -> ControlTarget:
        p = self.params
        h = max(float(view.height_agl_m), 0.0)
        lo_h, hi_h = p["MPC_LAND_ALT2"], max(p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"])
        frac = 1.0 if h >= hi_h else 0.0 if h <= lo_h or hi_h == lo_h else (h - lo_h) / (hi_h - lo_h)
        speed = p["MPC_LAND_SPEED"] + frac * max(p["MPC_Z_VEL_MAX_DN"] - p["MPC_LAND_SPEED"], 0.0)
        pos = np.array([self._latched_pos[0], self._latched_pos[1], view.pos_ned_m[2]])
        return ControlTarget(
            np.array([0.0, 0.0, speed]), pos, np.array([1.0, 1.0, 0.0]), self._latched_yaw, 0.0, 1.0, 1.0
        )

    def _limit_velocity(self, vel: np.ndarray) -> np.ndarray:
        p = self.params
        xy = _clip_norm(vel[:2], p["MPC_XY_VEL_MAX"])
        vz = float(np.clip(vel[2], -p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"]))
        return np.array([xy[0], xy[1], vz])

    def _yaw(self, sp: OffboardSetpoint) -> tuple[float, float, float]:
        """(yaw_rad, yaw_rate_rad_s, yaw_hold) for a setpoint: yaw if set, else yaw rate, else latched."""
        max_rate = math.radians(self.params["MPC_YAWRAUTO_MAX"])
        if math.isfinite(sp.yaw_rad):
            return sp.yaw_rad, 0.0, 1.0
        if math.isfinite(sp.yaw_rate_rad_s):
            return self._latched_yaw, float(np.clip(sp.yaw_rate_rad_s, -max_rate, max_rate)), 0.0
        return self._latched_yaw, 0.0, 1.0

    def _offboard_target(self, view: VehicleView, sp: OffboardSetpoint) -> ControlTarget:
        yaw, yaw_rate, yaw_hold = self._yaw(sp)
        if yaw_hold == 0.0:
            self._latched_yaw = float(view.yaw_rad)  # so that a later "no yaw" holds the current heading
        vec = np.array(sp.vec, dtype=float)
        if sp.kind is SetpointKind.POS_NED:
            # PX4's cascade: a P position loop (MPC_XY_P) gives a limited velocity setpoint for the velocity
            # loop. (It used to also engage the vehicle's own position hold on the same error: two
            # position loops in series, 68% overshoot on a 20 m step.)
            # The approach speed also follows a braking curve (half of MPC_ACC_HOR, the rest is margin for
            # the vehicle's lag), as PX4's trajectory generator would, so a far setpoint is not overshot.
            err = vec - view.pos_ned_m
            vel = self.params["MPC_XY_P"] * err
            dist = float(np.hypot(err[0], err[1]))
            brake = math.sqrt(2.0 * 0.5 * self.params["MPC_ACC_HOR"] * dist)
            vel[:2] = _clip_norm(vel[:2], brake)
            vel = self._limit_velocity(vel)
            return ControlTarget(vel, view.pos_ned_m.copy(), np.zeros(3), yaw, yaw_rate, yaw_hold, 1.0)
        if sp.kind is SetpointKind.VEL_BODY:
            c, s = math.cos(view.yaw_rad), math.sin(view.yaw_rad)
            vec = np.array([c * vec[0] - s * vec[1], s * vec[0] + c * vec[1], vec[2]])
        return ControlTarget(
            self._limit_velocity(vec), view.pos_ned_m.copy(), np.zeros(3), yaw, yaw_rate, yaw_hold, 1.0
        )
