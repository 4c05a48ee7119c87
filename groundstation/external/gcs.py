"""The ground station's MAVLink link to an external autopilot (pymavlink), and a one-way router.

One reader thread owns the link: every message from the autopilot is forwarded, byte for byte, to the
camera server's UDP port (as mavlink-router would: the GCS link carries the pose stream, and only one
process can own it), and the latest state the mission needs is kept. Commands go back on the same link
(to the address the autopilot sends from). Like QGroundControl, this station sends a 1 Hz heartbeat,
keeps the autopilot's STATUSTEXT messages (its own words for a refusal), and reads its readiness from
HEARTBEAT, SYS_STATUS (the pre-arm bit and sensor health), ESTIMATOR_STATUS when streamed, and fresh
local and global positions (PX4 sends them only while its estimate is valid). Simplified: one autopilot,
no MAVLink signing.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import socket
import threading
import time
from collections import deque
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: PX4 speaks MAVLink 2
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as C  # noqa: E402

log = logging.getLogger(__name__)

VEL_NED_MASK = 2503  # velocity + yaw (MAVSDK's VelocityNedYaw type_mask)
PX4_OFFBOARD = (6, 0)
PX4_HOLD = (4, 3)
LANDED_ON_GROUND = 1
PREARM_CHECK = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
HEALTH_SENSORS = {
    C.MAV_SYS_STATUS_SENSOR_3D_GYRO: "gyro", C.MAV_SYS_STATUS_SENSOR_3D_ACCEL: "accelerometer",
    C.MAV_SYS_STATUS_SENSOR_3D_MAG: "magnetometer", C.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE: "barometer",
    C.MAV_SYS_STATUS_SENSOR_GPS: "GPS", C.MAV_SYS_STATUS_AHRS: "AHRS",
}  # fmt: skip
EKF_NEEDED = (
    C.ESTIMATOR_ATTITUDE | C.ESTIMATOR_VELOCITY_HORIZ | C.ESTIMATOR_VELOCITY_VERT | C.ESTIMATOR_POS_HORIZ_REL
    | C.ESTIMATOR_POS_VERT_ABS
)  # fmt: skip
EKF_BAD = C.ESTIMATOR_GPS_GLITCH | C.ESTIMATOR_ACCEL_ERROR
HEARTBEAT_PERIOD_S = 1.0


class GcsError(RuntimeError):
    """The autopilot did not answer or refused a command; the message says which."""


def command_name(cmd: int) -> str:
    e = C.enums["MAV_CMD"].get(cmd)
    return e.name if e is not None else f"command {cmd}"


def result_name(result: int) -> str:
    e = C.enums["MAV_RESULT"].get(result)
    return e.name.removeprefix("MAV_RESULT_") if e is not None else str(result)


@dataclass(frozen=True)
class StatusText:
    wall_s: float  # this station's monotonic clock when it arrived
    severity: int
    text: str


class CommandRefused(GcsError):
    """A COMMAND_ACK other than ACCEPTED; ``texts`` are the autopilot's STATUSTEXT around it."""

    def __init__(self, command: int, result: int, texts: list[str]) -> None:
        texts = list(dict.fromkeys(texts))  # a retried refusal repeats its reason
        why = f" (autopilot: {' | '.join(texts)})" if texts else ""
        super().__init__(f"{command_name(command)} refused: {result_name(result)}{why}")
        self.command, self.result, self.texts = command, result, texts

    @property
    def temporary(self) -> bool:
        return self.result == C.MAV_RESULT_TEMPORARILY_REJECTED


@dataclass(frozen=True)
class VehicleState:
    """The autopilot's latest report (local NED, SI); ``t_s`` is its time since boot."""

    t_s: float
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    armed: bool
    custom_mode: int
    landed_state: int
    home_amsl_m: float | None
    baro_alt_m: float | None = None  # ALTITUDE.altitude_monotonic (PX4: the barometer's, not the estimate's)


class GcsLink:
    def __init__(self, url: str, forward_to: tuple[str, int] | None, sysid: int = 255, compid: int = 190):
        self.conn = mavutil.mavlink_connection(
            url, source_system=sysid, source_component=compid, dialect="common"
        )
        self.forward_to = forward_to
        self._fwd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if forward_to else None
        self._lock = threading.Lock()
        self._acks: queue.Queue = queue.Queue()
        self._state: dict = {"armed": False, "custom_mode": 0, "landed_state": 0, "home_amsl_m": None}
        self._seen: dict[str, float] = {}  # message type -> wall time of the latest
        self._sys_status: tuple[int, int, int] | None = None  # present, enabled, health
        self._ekf_flags: int | None = None
        self.statustexts: deque[StatusText] = deque(maxlen=500)
        self._chunks: dict[int, list[str]] = {}
        self.statustext_window_s = 5.0
        self.target_system = 0
        self.counts = {"received": 0, "forwarded": 0, "bad": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gcs-link", daemon=True)
        self._thread.start()
        self._hb_thread = threading.Thread(target=self._heartbeats, name="gcs-heartbeat", daemon=True)
        self._hb_thread.start()

    def _heartbeats(self) -> None:
        """1 Hz GCS heartbeat (as QGroundControl): PX4 counts a ground station only while it hears one."""
        while not self._stop.wait(HEARTBEAT_PERIOD_S):
            try:
                self.conn.mav.heartbeat_send(
                    C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, C.MAV_STATE_ACTIVE
                )
            except OSError as exc:  # no peer yet (udpin before the first datagram)
                log.debug("heartbeat not sent: %s", exc)

    # ---- reader --------------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_match(blocking=True, timeout=0.1)
            except Exception as exc:  # garbage on the link must not stop the router
                self.counts["bad"] += 1
                log.debug("unreadable datagram: %s", exc)
                continue
            if msg is None:
                continue
            if msg.get_type() == "BAD_DATA":
                self.counts["bad"] += 1
                continue
            self.counts["received"] += 1
            if self._fwd is not None:
                self._fwd.sendto(msg.get_msgbuf(), self.forward_to)
                self.counts["forwarded"] += 1
            self._update(msg)

    def _update(self, msg) -> None:
        kind = msg.get_type()
        with self._lock:
            s = self._state
            if kind != "HEARTBEAT" or (
                msg.autopilot != C.MAV_AUTOPILOT_INVALID and msg.type != C.MAV_TYPE_GCS
            ):
                self._seen[kind] = time.monotonic()
            if kind == "STATUSTEXT":
                self._statustext(msg)
            elif kind == "SYS_STATUS":
                self._sys_status = (msg.onboard_control_sensors_present, msg.onboard_control_sensors_enabled,
                                    msg.onboard_control_sensors_health)  # fmt: skip
            elif kind == "ESTIMATOR_STATUS":
                self._ekf_flags = msg.flags
            if (
                kind == "HEARTBEAT"
                and msg.autopilot != C.MAV_AUTOPILOT_INVALID
                and msg.type != C.MAV_TYPE_GCS
            ):
                self.target_system = self.target_system or msg.get_srcSystem()
                s["armed"] = bool(msg.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED)
                s["custom_mode"] = msg.custom_mode
            elif kind == "LOCAL_POSITION_NED":
                s["t_s"] = msg.time_boot_ms * 1e-3
                s["pos"], s["vel"] = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
            elif kind == "EXTENDED_SYS_STATE":
                s["landed_state"] = msg.landed_state
            elif kind == "GLOBAL_POSITION_INT":
                s["home_amsl_m"] = (msg.alt - msg.relative_alt) * 1e-3
            elif kind == "ALTITUDE":
                s["baro_alt_m"] = msg.altitude_monotonic if math.isfinite(msg.altitude_monotonic) else None
            elif kind == "COMMAND_ACK":
                self._acks.put(msg)

    def _statustext(self, msg) -> None:
        """Keep a STATUSTEXT; chunks (MAVLink 2 ``id`` != 0) are joined until one shorter than 50 bytes."""
        text = msg.text if isinstance(msg.text, str) else str(msg.text)
        if getattr(msg, "id", 0):
            self._chunks.setdefault(msg.id, []).append(text)
            if len(text.encode()) >= 50 and len(self._chunks) < 16:
                return
            text = "".join(self._chunks.pop(msg.id, []))
        text = text.rstrip("\t\x00 ")
        self.statustexts.append(StatusText(time.monotonic(), msg.severity, text))
        log.info("autopilot says: %s", text)

    def state(self) -> VehicleState | None:
        with self._lock:
            s = dict(self._state)
        if "pos" not in s or not self.target_system:
            return None
        return VehicleState(s["t_s"], s["pos"], s["vel"], s["armed"], s["custom_mode"], s["landed_state"],
                            s["home_amsl_m"], s.get("baro_alt_m"))  # fmt: skip

    def wait_state(self, timeout_s: float) -> VehicleState:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            st = self.state()
            if st is not None and st.home_amsl_m is not None:
                return st
            time.sleep(0.05)
        raise GcsError(f"no heartbeat, local and global position from the autopilot within {timeout_s:.0f} s")

    def texts_since(self, wall_s: float) -> list[str]:
        """The autopilot's STATUSTEXT since ``wall_s`` (this station's monotonic clock), oldest first."""
        with self._lock:
            return [t.text for t in self.statustexts if t.wall_s >= wall_s]

    def readiness_problems(
        self, heartbeat_timeout_s: float = 3.0, position_timeout_s: float = 2.0
    ) -> list[str]:
        """What keeps the autopilot from being ready to arm, as a ground station reads it; [] when ready."""
        now = time.monotonic()
        with self._lock:
            seen, sys_status, ekf = dict(self._seen), self._sys_status, self._ekf_flags
            home = self._state["home_amsl_m"]
            texts = [t.text for t in self.statustexts]

        def stale(kind: str, limit: float) -> bool:
            return now - seen.get(kind, -math.inf) > limit

        out = []
        if stale("HEARTBEAT", heartbeat_timeout_s):
            out.append("no heartbeat from the autopilot")
        if sys_status is None:
            out.append("no SYS_STATUS yet")
        else:
            present, enabled, health = sys_status
            if not health & PREARM_CHECK:  # PX4 sets it in health only, ArduPilot in present too
                out.append("pre-arm checks failing (SYS_STATUS)")
            bad = [name for bit, name in HEALTH_SENSORS.items() if enabled & bit and not health & bit]
            if bad:
                out.append("unhealthy: " + ", ".join(bad))
        if ekf is not None and (ekf & EKF_NEEDED != EKF_NEEDED or ekf & EKF_BAD):
            out.append(f"estimator not ready (ESTIMATOR_STATUS flags 0x{ekf:x})")
        if stale("LOCAL_POSITION_NED", position_timeout_s):
            out.append("no valid local position")
        if stale("GLOBAL_POSITION_INT", position_timeout_s) or home is None:
            out.append("no valid global position")
        lost = [t for t in texts if "mission computer lost" in t or "Onboard controller regained" in t]
        if lost and "lost" in lost[-1]:
            out.append(f"autopilot: {lost[-1]}")
        return out

    # ---- commands ------------------------------------------------------------------------------
    def command(self, cmd: int, *params: float, retries: int = 3, timeout_s: float = 1.0) -> None:
        """COMMAND_LONG with retries on silence; CommandRefused (with the autopilot's STATUSTEXT from
        ``statustext_window_s`` before it) unless ACCEPTED, GcsError when no ACK came."""
        p = list(params) + [0.0] * (7 - len(params))
        t_sent = time.monotonic()
        for attempt in range(retries):
            while not self._acks.empty():
                self._acks.get_nowait()
            self.conn.mav.command_long_send(self.target_system, 1, cmd, attempt, *p)
            deadline = time.monotonic() + timeout_s
            while (left := deadline - time.monotonic()) > 0:
                try:
                    ack = self._acks.get(timeout=left)
                except queue.Empty:
                    break
                if ack.command != cmd:
                    continue
                if ack.result == C.MAV_RESULT_ACCEPTED:
                    return
                if ack.result != C.MAV_RESULT_IN_PROGRESS:
                    time.sleep(0.2)  # PX4 says why in a STATUSTEXT around its ACK
                    raise CommandRefused(cmd, ack.result, self.texts_since(t_sent - self.statustext_window_s))
        raise GcsError(f"{command_name(cmd)}: no COMMAND_ACK after {retries} tries")

    def request_rate(self, msg_id: int, rate_hz: float) -> None:
        """SET_MESSAGE_INTERVAL, best effort (an autopilot may refuse it; the default rate then stays)."""
        try:
            self.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / rate_hz, retries=1)
        except GcsError as exc:
            log.info("rate of message %d not changed: %s", msg_id, exc)

    def set_mode(self, main_sub: tuple[int, int]) -> None:
        self.command(C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, *main_sub)

    def arm(self) -> None:
        self.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)

    def takeoff(self, alt_amsl_m: float) -> None:
        nan = math.nan
        self.command(C.MAV_CMD_NAV_TAKEOFF, -1.0, 0.0, 0.0, nan, nan, nan, alt_amsl_m)

    def velocity_setpoint(self, vel_ned_m_s: tuple[float, float, float], yaw_rad: float) -> None:
        self.conn.mav.set_position_target_local_ned_send(
            0, self.target_system, 1, C.MAV_FRAME_LOCAL_NED, VEL_NED_MASK, 0, 0, 0, *map(float, vel_ned_m_s),
            0, 0, 0, float(yaw_rad), 0,
        )  # fmt: skip

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._hb_thread.join(timeout=2.0)
        if self._fwd is not None:
            self._fwd.close()
        self.conn.close()
