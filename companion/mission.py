"""The landing mission: one linear state machine, free of I/O (the runtime executes its decisions).

    wait link -> wait health -> (arm + take off, if on the ground) -> hold
      -> on 'land' (or --auto-land): setpoint first, offboard start -> acquire -> track (descend in cone)
      -> final (rangefinder, steering to the pad estimate from ``final_handover_height_m`` down or once
         the pad overflows the frame) -> land (autopilot LAND) -> done

Failsafes: target unseen -> stop and hold; unseen for ``lost_after_s`` -> back to acquire, which holds
``acquire_hold_s`` then climbs or descends to ``search_height_m`` and holds there (except below
``blind_final_max_height_m`` with the last measurement aligned: a pad that grew too big for the
detector starts the final descent on the last estimate); camera stale or detector error ->
FAILSAFE_HOLD (zero velocity, offboard kept) until frames and detections return, then acquire again
(the final descent needs no camera and carries on); link lost -> wait link, and the landing resumes
after reconnection; 'abort' or the pilot leaving offboard -> autopilot Hold, ABORTED (a new 'land' restarts).

``step`` is called once per camera frame and also when the camera times out, with the autopilot's time
``t_s``; it returns a ``Decision``: the phase, the autopilot actions to perform (awaited, in order,
before the setpoint goes out, except that a START_OFFBOARD is preceded by its setpoint), and the
velocity setpoint, if any. It runs the handler of the current phase from ``Mission.HANDLERS``; what the
landing has built up so far is one ``LandingProgress``, replaced by a fresh one on every new 'land'.
Every threshold is a ``MissionConfig`` field (the controller's own are in ``ControlConfig``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import ClassVar

import numpy as np

from companion.config import ControlConfig, MissionConfig
from companion.control import BoxError, Intrinsics, LandingController
from companion.tracking import Track
from msgs import CompanionPhase as Phase
from msgs.lockstep import elapsed_s

log = logging.getLogger(__name__)

OFFBOARD_PHASES = frozenset({Phase.ACQUIRE, Phase.TRACK, Phase.FINAL, Phase.FAILSAFE_HOLD})
# Phases that may be stepped between camera frames: they never send a setpoint.
IDLE_TICK_PHASES = frozenset({Phase.WAIT_LINK, Phase.WAIT_HEALTH, Phase.TAKEOFF, Phase.LAND, Phase.DONE})


class Action(Enum):
    ARM = "arm"
    TAKEOFF = "takeoff"
    START_OFFBOARD = "start_offboard"
    STOP_OFFBOARD = "stop_offboard"  # to the autopilot's Hold
    LAND = "land"
    DISARM = "disarm"


@dataclass(frozen=True)
class VehicleView:
    """What the autopilot reports, at (or just after) the frame's stamp."""

    t_s: float  # autopilot time since boot
    connected: bool = True
    healthy: bool = True  # local and home position ok
    armed: bool = True
    in_air: bool = True
    on_ground: bool = False  # landed state ON_GROUND
    offboard: bool = False  # flight mode is OFFBOARD
    q_wxyz: tuple[float, float, float, float] | None = None
    pos_ned_m: np.ndarray | None = None
    height_m: float | None = None  # above the ground below: rangefinder, else relative altitude
    range_m: float | None = None  # a valid rangefinder reading


@dataclass(frozen=True)
class Perception:
    frame: bool  # a new frame was processed in this step
    camera_stale: bool
    detector_ok: bool = True
    target: Track | None = None  # the selected track (confirmed), possibly coasting
    intrinsics: Intrinsics | None = None


@dataclass(frozen=True)
class Decision:
    phase: Phase
    actions: tuple[Action, ...] = ()
    vel_ned_m_s: np.ndarray | None = None  # None: send no setpoint
    error: BoxError | None = None
    reason: str | None = None


@dataclass
class LandingProgress:
    """What one landing builds up. A new 'land' replaces it with a fresh one, so the landing starts from
    nothing, as a fresh companion would."""

    last_error: BoxError | None = None  # the last measurement of the pad
    last_cmd_ned_m_s: np.ndarray | None = None  # the velocity commanded on the last measurement
    t_seen_s: float = -math.inf  # when the target was last measured
    t_landed_s: float = math.inf  # first seen on the ground in LAND (moved on at each disarm retry)
    land_commanded: bool = False  # LAND was sent: a link lost after it ends in DONE, not a new take-off
    offboard_seen: bool = False  # the autopilot reported OFFBOARD since the start (leaving it then aborts)
    retry_offboard_at_s: float = -math.inf  # a refused offboard start is retried from this time


Handler = Callable[["Mission", VehicleView, Perception, float], Decision]


class Mission:
    """The state machine: ``phase``, the landing's ``progress`` and the controller; ``HANDLERS`` (at the end
    of the class) maps each phase to the method that steps it."""

    def __init__(self, mission: MissionConfig, control: ControlConfig):
        self.cfg = mission
        self.controller = LandingController(control)
        self.phase = Phase.WAIT_LINK
        self.land_requested = mission.auto_land
        self._abort_requested = False
        self._t_phase = 0.0  # when the current phase began
        self.progress = LandingProgress()

    # --- commands (from the queryable) -------------------------------------------------------------

    def request_land(self) -> str | None:
        """Start a landing, or restart one from Hold; None if taken, else why not.

        Taken in HOLD, ABORTED and DONE (acted on at the next step, once the vehicle is aloft and armed),
        queued while waiting for link or health and while taking off, and taken in the offboard phases,
        where the landing in progress starts over from HOLD with nothing carried over (a ground station
        that resets the simulator reuses one companion for many trials). Refused while touching down."""
        if self.phase is Phase.LAND:
            return "touching down"
        self.land_requested = True
        self._abort_requested = False
        self.progress = LandingProgress()
        if self.phase in OFFBOARD_PHASES:
            log.info("mission: %s -> hold (a new 'land' restarts the landing)", self.phase.value)
            self.phase = Phase.HOLD
        return None

    def request_abort(self) -> None:
        self._abort_requested = True

    def action_failed(self, action: Action, t_s: float, why: str) -> None:
        """The runtime reports a refused command; offboard start is retried after a pause."""
        log.warning("mission: %s failed: %s", action.value, why)
        if action is Action.START_OFFBOARD:
            self._go(Phase.HOLD, t_s)
            self.progress.retry_offboard_at_s = t_s + self.cfg.offboard_retry_s

    # --- the state machine -------------------------------------------------------------------------

    def _go(self, phase: Phase, t_s: float) -> None:
        if phase is not self.phase:
            log.info("mission: %s -> %s (t=%.2f s)", self.phase.value, phase.value, t_s)
            self.phase = phase
            self._t_phase = t_s

    def step(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        dt_s = float(np.clip(dt_s, self.cfg.min_step_s, self.cfg.max_step_s))
        if not v.connected:
            self.progress.offboard_seen = False
            self._go(Phase.WAIT_LINK, v.t_s)
            return Decision(self.phase, reason="MAVLink link lost")
        if self._abort_requested:
            self._abort_requested = False
            self.land_requested = False
            if self.phase in OFFBOARD_PHASES or self.phase is Phase.HOLD:
                self._go(Phase.ABORTED, v.t_s)
                return Decision(self.phase, (Action.STOP_OFFBOARD,), reason="abort requested")
        if self.phase in OFFBOARD_PHASES:
            self.progress.offboard_seen |= v.offboard
            if self.progress.offboard_seen and not v.offboard:
                self.land_requested = False
                self._go(Phase.ABORTED, v.t_s)
                return Decision(self.phase, reason="the autopilot left offboard (pilot or failsafe)")
        return self.HANDLERS[self.phase](self, v, p, dt_s)

    def _on_wait_link(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        self._go(Phase.WAIT_HEALTH, v.t_s)
        return self._on_wait_health(v, p, dt_s)

    def _on_wait_health(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        if not v.healthy:
            return Decision(self.phase, reason="waiting for position and home")
        if v.in_air and v.armed:
            self._go(Phase.HOLD, v.t_s)
            return Decision(self.phase)
        if self.progress.land_commanded:  # the link dropped during the landing and the vehicle is down now
            self._go(Phase.DONE, v.t_s)
            return Decision(self.phase)
        if self.cfg.takeoff_if_on_ground:
            self._go(Phase.TAKEOFF, v.t_s)
            return Decision(self.phase, (Action.ARM, Action.TAKEOFF))
        return Decision(self.phase, reason="on the ground")

    def _on_takeoff(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        if (
            v.in_air
            and v.height_m is not None
            and v.height_m >= self.cfg.takeoff_done_frac * self.cfg.takeoff_height_m
        ):
            self._go(Phase.HOLD, v.t_s)
        return Decision(self.phase)

    def _on_hold(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        ready = (
            self.land_requested
            and not p.camera_stale
            and elapsed_s(v.t_s, self.progress.retry_offboard_at_s) >= 0
        )
        if not ready:
            return Decision(self.phase, reason="waiting for the camera" if self.land_requested else None)
        self.controller.reset()
        self.progress.last_error = None
        self.progress.offboard_seen = False
        self._go(Phase.ACQUIRE, v.t_s)
        return Decision(self.phase, (Action.START_OFFBOARD,), self.controller.hold(dt_s))

    def _on_aborted(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        if self.land_requested:
            self._go(Phase.HOLD, v.t_s)
            return self._on_hold(v, p, dt_s)
        return Decision(self.phase)

    def _measure(self, v: VehicleView, p: Perception) -> BoxError | None:
        t = p.target
        if not p.frame or t is None or t.time_since_update > 0 or v.q_wxyz is None or not v.height_m:
            return None
        err = self.controller.box_error(t.box_xyxy_px, p.intrinsics, v.q_wxyz, v.height_m)
        if err is not None:
            self.progress.t_seen_s = v.t_s
            self.progress.last_error = err
        return err

    def _camera_failsafe(self, v: VehicleView, p: Perception, dt_s: float) -> Decision | None:
        if p.camera_stale or not p.detector_ok:
            self._go(Phase.FAILSAFE_HOLD, v.t_s)
            why = "camera stale" if p.camera_stale else "detector error"
            return Decision(self.phase, vel_ned_m_s=self.controller.hold(dt_s), reason=why)
        return None

    def _on_failsafe_hold(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        if (d := self._camera_failsafe(v, p, dt_s)) is not None:
            return d
        self._go(Phase.ACQUIRE, v.t_s)
        return self._on_acquire(v, p, dt_s)

    def _on_acquire(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        if (d := self._camera_failsafe(v, p, dt_s)) is not None:
            return d
        err = self._measure(v, p)
        if err is not None:
            self._go(Phase.TRACK, v.t_s)
            return self._track(v, err, dt_s)
        searching = elapsed_s(v.t_s, max(self._t_phase, self.progress.t_seen_s)) >= self.cfg.acquire_hold_s
        climb = self._search_climb(v.height_m) if searching else 0.0
        return Decision(
            self.phase, vel_ned_m_s=self.controller.hold(dt_s, climb), reason="searching" if climb else None
        )

    def _search_climb(self, height_m: float | None) -> float:
        """Vertical speed (up > 0) toward ``search_height_m``: a pad that is too small from the top of the
        box is looked for lower down, one lost low is looked for higher up; 0 within the tolerance."""
        if height_m is None:
            return 0.0
        gap = self.cfg.search_height_m - height_m
        if abs(gap) <= self.cfg.search_height_tol_m:
            return 0.0
        return math.copysign(min(self.cfg.search_speed_m_s, abs(gap)), gap)

    def _on_track(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        if (d := self._camera_failsafe(v, p, dt_s)) is not None:
            return d
        err = self._measure(v, p)
        if err is not None:
            return self._track(v, err, dt_s)
        if elapsed_s(v.t_s, self.progress.t_seen_s) > self.cfg.lost_after_s:
            if self._blind_final_ok(v):
                self._go(Phase.FINAL, v.t_s)
                d = self._on_final(v, p, dt_s)
                return Decision(
                    d.phase, d.actions, d.vel_ned_m_s, reason="target lost low: final on the last estimate"
                )
            self._go(Phase.ACQUIRE, v.t_s)
            return Decision(self.phase, vel_ned_m_s=self.controller.hold(dt_s), reason="target lost")
        last = self.progress.last_cmd_ned_m_s
        if self.cfg.coast_between_fixes and last is not None:
            # between fixes (unseen, not yet lost): the last fix's command goes on, so a detector that
            # sees the pad in only some frames (night) still brings the vehicle over it and down in time
            return Decision(self.phase, vel_ned_m_s=self.controller.coast(last, dt_s), reason="target unseen")
        return Decision(self.phase, vel_ned_m_s=self.controller.hold(dt_s), reason="target unseen")

    def _blind_final_ok(self, v: VehicleView) -> bool:
        """Lost near the ground while aligned: the detector gave up on a pad too big for it."""
        last = self.progress.last_error
        return (
            last is not None
            and last.aligned
            and self.controller.pad_estimate_ned_m is not None
            and v.height_m is not None
            and v.height_m <= self.cfg.blind_final_max_height_m
        )

    def _track(self, v: VehicleView, err: BoxError, dt_s: float) -> Decision:
        cmd = self.controller.track(err, dt_s, v.pos_ned_m)  # also folds this fix into the pad estimate
        low = (
            self.cfg.final_handover_height_m > 0
            and v.height_m is not None
            and v.height_m <= self.cfg.final_handover_height_m
            and self.controller.pad_estimate_ned_m is not None
        )
        if err.aligned and (err.overflow or low):
            self._go(Phase.FINAL, v.t_s)
            return self._on_final(v, None, dt_s, err)  # type: ignore[arg-type]
        self.progress.last_cmd_ned_m_s = cmd
        return Decision(self.phase, vel_ned_m_s=cmd, error=err)

    def _on_final(
        self, v: VehicleView, p: Perception | None, dt_s: float, err: BoxError | None = None
    ) -> Decision:
        if v.on_ground or (v.range_m is not None and v.range_m <= self.cfg.touchdown_range_m):
            self._go(Phase.LAND, v.t_s)
            self.progress.land_commanded = True
            return Decision(self.phase, (Action.LAND,), reason="touchdown")
        return Decision(
            self.phase, vel_ned_m_s=self.controller.final(dt_s, v.pos_ned_m, v.range_m), error=err
        )

    def _on_land(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        log.debug("land: t %.2f on_ground %s armed %s in_air %s", v.t_s, v.on_ground, v.armed, v.in_air)
        if v.on_ground and self.progress.t_landed_s == math.inf:
            self.progress.t_landed_s = v.t_s
        if v.on_ground and not v.armed:
            self.land_requested = False
            self._go(Phase.DONE, v.t_s)
            return Decision(self.phase)
        if v.on_ground and elapsed_s(v.t_s, self.progress.t_landed_s) >= self.cfg.landed_disarm_wait_s:
            self.progress.t_landed_s = v.t_s  # retry the disarm after another wait
            return Decision(self.phase, (Action.DISARM,), reason="still armed after landing")
        return Decision(self.phase)

    def _on_done(self, v: VehicleView, p: Perception, dt_s: float) -> Decision:
        if self.land_requested and v.in_air and v.armed and not v.on_ground:  # the sim was reset aloft
            self._go(Phase.HOLD, v.t_s)  # (request_land has reset the landing's state)
            return self._on_hold(v, p, dt_s)
        return Decision(self.phase)

    # The state machine, one handler per phase (each returns the step's decision; it may move on first).
    HANDLERS: ClassVar[dict[Phase, Handler]] = {
        Phase.WAIT_LINK: _on_wait_link,
        Phase.WAIT_HEALTH: _on_wait_health,
        Phase.TAKEOFF: _on_takeoff,
        Phase.HOLD: _on_hold,
        Phase.ACQUIRE: _on_acquire,
        Phase.TRACK: _on_track,
        Phase.FINAL: _on_final,
        Phase.LAND: _on_land,
        Phase.DONE: _on_done,
        Phase.FAILSAFE_HOLD: _on_failsafe_hold,
        Phase.ABORTED: _on_aborted,
    }
