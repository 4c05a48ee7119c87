"""Take off and fly to the start point through the GCS link, then hand over in Hold.

PX4's own way from a ground station: arm, NAV_TAKEOFF to a low height, then offboard setpoints
(streamed before and during OFFBOARD, as PX4 requires) to the start point, and once it has settled
there, Hold (AUTO.LOITER), so the companion's 'land' starts from a hovering vehicle. The setpoints are
velocities from a proportional law with a speed limit (the station closes the position loop on the
telemetry): gentler on a heavy vehicle than a 30 m position step, and flown alike by every autopilot.
Before arming it waits until the autopilot is ready and reads the ground it stands on
(``groundstation/external/ready.py``); a temporarily rejected command is retried within that bound.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from groundstation.external.config import PositioningConfig, ReadinessConfig
from groundstation.external.gcs import (
    LANDED_ON_GROUND,
    PX4_HOLD,
    PX4_OFFBOARD,
    CommandRefused,
    GcsError,
    GcsLink,
)
from groundstation.external.ready import GroundReference, NotReady, ground_reference, wait_ready, with_retry

log = logging.getLogger(__name__)

PX4_TAKEOFF_MODE = (4 << 16) | (2 << 24)
ALTITUDE_MSG_ID = 141
PX4_OFFBOARD_MODE = PX4_OFFBOARD[0] << 16
MODE_WATCH_S = 2.0  # a mode not taken after this long is asked for again
PX4_HOLD_MODE = (PX4_HOLD[0] << 16) | (PX4_HOLD[1] << 24)  # custom_mode of AUTO.LOITER


def _wait(pred, timeout_s: float, what: str, stop: threading.Event) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if stop.is_set():
            raise GcsError(f"interrupted while waiting for {what}")
        if pred():
            return
        time.sleep(0.05)
    raise GcsError(f"timed out after {timeout_s:.0f} s waiting for {what}")


def take_off(
    link: GcsLink, cfg: PositioningConfig, ready: ReadinessConfig, stop: threading.Event,
    extra_checks: Callable[[], list[str]] = lambda: [],
) -> GroundReference | None:  # fmt: skip
    """Hold, read the ground, wait until ready, arm and climb ``takeoff_height_m`` above it (skipped, and
    None returned, when already flying)."""
    deadline = time.monotonic() + ready.timeout_s
    st = link.wait_state(ready.timeout_s)
    if st.armed and st.landed_state != LANDED_ON_GROUND:
        log.info("already in the air at %s: no take-off", st.pos_ned_m)
        return None
    if st.custom_mode != PX4_HOLD_MODE:  # PX4 goes back to the user's last mode (OFFBOARD) after an auto-land
        # and disarm, and refuses to arm there without setpoints ("Resolve system health failures first")
        with_retry("hold", lambda: link.set_mode(PX4_HOLD), ready, deadline, stop)
    link.request_rate(ALTITUDE_MSG_ID, ready.baro_rate_hz)  # the barometer, for the vertical score
    ground = ground_reference(link, ready, deadline, stop)
    try:
        wait_ready(link, ready, deadline, stop, extra_checks)
    except NotReady as not_ready:  # try once, as a pilot would: the autopilot's refusal says why in its words
        try:
            link.arm()
        except CommandRefused as exc:
            raise CommandRefused(exc.command, exc.result, [*exc.texts, str(not_ready)]) from None
        log.warning("armed although %s", not_ready)
    with_retry("arm", link.arm, ready, deadline, stop)
    with_retry("take-off", lambda: link.takeoff(st.home_amsl_m + cfg.takeoff_height_m), ready, deadline, stop)
    log.info("take-off to %.1f m above the ground (local z %.2f m at rest)", cfg.takeoff_height_m, ground.z_m)

    def climbed() -> bool:  # and the take-off mode has ended (PX4 then holds): no race with OFFBOARD
        s = link.state()
        high = s is not None and ground.z_m - s.pos_ned_m[2] >= 0.8 * cfg.takeoff_height_m
        return high and s.custom_mode != PX4_TAKEOFF_MODE

    _wait(climbed, cfg.timeout_s, "the take-off height", stop)
    return ground


class SetpointStream:
    """Velocity setpoints toward a target at a fixed rate in a thread (PX4 leaves OFFBOARD when they stop).

    v = clip(gain * (target - pos)), |v_xy| <= max_speed_xy, |v_z| <= max_speed_z."""

    def __init__(self, link: GcsLink, target_ned_m, yaw_rad: float, cfg: PositioningConfig) -> None:
        self.link, self.target, self.yaw = link, np.asarray(target_ned_m, dtype=float), yaw_rad
        self.cfg, self.period = cfg, 1.0 / cfg.setpoint_rate_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="setpoints", daemon=True)
        self._thread.start()

    def velocity(self, pos_ned_m) -> np.ndarray:
        v = self.cfg.gain_1_s * (self.target - np.asarray(pos_ned_m, dtype=float))
        vxy = float(np.hypot(v[0], v[1]))
        if vxy > self.cfg.max_speed_xy_m_s:
            v[:2] *= self.cfg.max_speed_xy_m_s / vxy
        v[2] = float(np.clip(v[2], -self.cfg.max_speed_z_m_s, self.cfg.max_speed_z_m_s))
        return v

    def _run(self) -> None:
        while not self._stop.is_set():
            s = self.link.state()
            v = np.zeros(3) if s is None else self.velocity(s.pos_ned_m)
            self.link.velocity_setpoint(tuple(v), self.yaw)
            self._stop.wait(self.period)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def fly_to(
    link: GcsLink, target_ned_m, yaw_rad: float, cfg: PositioningConfig, ready: ReadinessConfig,
    stop: threading.Event,
) -> float:  # fmt: skip
    """Offboard position control to ``target_ned_m``, settle, then Hold; returns the wall time taken."""
    t0 = time.monotonic()
    stream = SetpointStream(link, target_ned_m, yaw_rad, cfg)
    try:
        time.sleep(3 * stream.period)  # setpoints first, then OFFBOARD
        with_retry(
            "offboard", lambda: link.set_mode(PX4_OFFBOARD), ready, time.monotonic() + ready.timeout_s, stop
        )
        settled_since: list[float] = []
        off_mode_since: list[float] = []

        def settled() -> bool:
            s = link.state()
            if s is None:
                return False
            if s.custom_mode != PX4_OFFBOARD_MODE:  # left (or never took) OFFBOARD: ask again after a while
                off_mode_since[:] = off_mode_since or [time.monotonic()]
                if time.monotonic() - off_mode_since[0] > MODE_WATCH_S:
                    log.warning("not in OFFBOARD (custom mode 0x%x): asking again", s.custom_mode)
                    link.set_mode(PX4_OFFBOARD)
                    off_mode_since.clear()
            else:
                off_mode_since.clear()
            near = math.dist(s.pos_ned_m, target_ned_m) <= cfg.arrive_tol_m
            slow = float(np.linalg.norm(s.vel_ned_m_s)) <= cfg.settle_speed_m_s
            if not (near and slow):
                settled_since.clear()
                return False
            settled_since[:] = settled_since or [time.monotonic()]
            return time.monotonic() - settled_since[0] >= cfg.settle_s

        _wait(settled, cfg.timeout_s, f"the start point {tuple(round(x, 1) for x in target_ned_m)}", stop)
        with_retry("hold", lambda: link.set_mode(PX4_HOLD), ready, time.monotonic() + ready.timeout_s, stop)
    finally:
        stream.close()
    log.info("at the start point after %.1f s: Hold", time.monotonic() - t0)
    return time.monotonic() - t0
