"""A small pymavlink ground-station client (tests, benchmarks): a real GCS on a real UDP socket."""

from __future__ import annotations

import os
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as C  # noqa: E402

VEL_NED_MASK = 2503  # MAVSDK's VelocityNedYaw type_mask
HOLD = (4 << 16) | (3 << 24)
LAND = (4 << 16) | (6 << 24)
OFFBOARD = 6 << 16


def connect(port: int, key: bytes | None = None, trust_incoming: bool = False) -> mavutil.mavfile:
    """Listen on ``port`` until the autopilot's first heartbeat. ``key`` signs what we send;
    ``trust_incoming`` accepts incoming messages whatever their signature (a client with a wrong key
    that must still hear the autopilot, to show that *its* commands are the ones refused)."""
    conn = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{port}", source_system=255, source_component=190, dialect="common"
    )
    if key is not None:
        accept_any = (lambda *_: True) if trust_incoming else None
        conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=accept_any)
    conn.wait_heartbeat(timeout=15)
    return conn


def recv(conn: mavutil.mavfile, msg_type: str | list[str], timeout_s: float = 3.0, cond=None):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type=msg_type, blocking=True, timeout=max(0.01, deadline - time.monotonic()))
        if m is not None and (cond is None or cond(m)):
            return m
    return None


def command(conn: mavutil.mavfile, cmd: int, *params: float, timeout_s: float = 2.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(conn.target_system, 1, cmd, 0, *p)
    return recv(conn, "COMMAND_ACK", timeout_s, cond=lambda m: m.command == cmd)


def set_mode(conn: mavutil.mavfile, main: int, sub: int = 0):
    return command(conn, C.MAV_CMD_DO_SET_MODE, C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub)


def velocity_setpoint(conn: mavutil.mavfile, vn: float, ve: float, vd: float, yaw: float = 0.0) -> None:
    conn.mav.set_position_target_local_ned_send(
        0, conn.target_system, 1, C.MAV_FRAME_LOCAL_NED, VEL_NED_MASK, 0, 0, 0, vn, ve, vd, 0, 0, 0, yaw, 0
    )


def mode_of(conn: mavutil.mavfile, timeout_s: float = 3.0) -> int | None:
    hb = recv(conn, "HEARTBEAT", timeout_s)
    return None if hb is None else hb.custom_mode
