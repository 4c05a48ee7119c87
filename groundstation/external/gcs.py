"""The ground station's MAVLink link to an external autopilot (pymavlink), and a one-way router.

One reader thread owns the link: every message from the autopilot is forwarded, byte for byte, to the
camera server's UDP port (as mavlink-router would: the GCS link carries the pose stream, and only one
process can own it), and the latest state the mission needs is kept. Commands go back on the same link
(to the address the autopilot sends from). Simplified: one autopilot, no MAVLink signing.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import socket
import threading
import time
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: PX4 speaks MAVLink 2
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as C  # noqa: E402

log = logging.getLogger(__name__)

VEL_NED_MASK = 2503  # velocity + yaw (MAVSDK's VelocityNedYaw type_mask)
PX4_OFFBOARD = (6, 0)
PX4_HOLD = (4, 3)
LANDED_ON_GROUND = 1


class GcsError(RuntimeError):
    """The autopilot did not answer or refused a command; the message says which."""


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
        self.target_system = 0
        self.counts = {"received": 0, "forwarded": 0, "bad": 0}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="gcs-link", daemon=True)
        self._thread.start()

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
            elif kind == "COMMAND_ACK":
                self._acks.put(msg)

    def state(self) -> VehicleState | None:
        with self._lock:
            s = dict(self._state)
        if "pos" not in s or not self.target_system:
            return None
        return VehicleState(s["t_s"], s["pos"], s["vel"], s["armed"], s["custom_mode"], s["landed_state"],
                            s["home_amsl_m"])  # fmt: skip

    def wait_state(self, timeout_s: float) -> VehicleState:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            st = self.state()
            if st is not None and st.home_amsl_m is not None:
                return st
            time.sleep(0.05)
        raise GcsError(f"no heartbeat, local and global position from the autopilot within {timeout_s:.0f} s")

    # ---- commands ------------------------------------------------------------------------------
    def command(self, cmd: int, *params: float, retries: int = 3, timeout_s: float = 1.0) -> None:
        """COMMAND_LONG with retries; GcsError unless it is ACCEPTED."""
        p = list(params) + [0.0] * (7 - len(params))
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
                    raise GcsError(f"command {cmd} refused (MAV_RESULT {ack.result})")
        raise GcsError(f"command {cmd}: no COMMAND_ACK after {retries} tries")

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
        if self._fwd is not None:
            self._fwd.close()
        self.conn.close()
