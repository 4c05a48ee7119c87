"""Offboard loss: when setpoints stop, the mode leaves OFFBOARD after COM_OF_LOSS_T (1.0-1.5 s) and the
vehicle holds position; after COM_OBL_RC_ACT is set to land (live, over the parameter protocol), it lands."""

import math
import struct
import time

import pytest

from sitl.app.harness import SimLink, SitlProcessHandle
from sitl.mavlink import client as mc
from sitl.mavlink.client import C


@pytest.fixture(scope="module")
def sitl():
    with SitlProcessHandle("--no-camera", "--start-ned", "0", "0", "-25") as h:
        link = SimLink(h.ports.zenoh_endpoint)
        try:
            yield h, link
        finally:
            link.close()


def _offboard_then_stop(conn, vn: float) -> float:
    """Stream a velocity for 2 s in offboard, stop; returns the wall time of the last setpoint."""
    for _ in range(10):
        mc.velocity_setpoint(conn, vn, 0.0, 0.0)
        time.sleep(0.05)
    assert mc.set_mode(conn, 6).result == C.MAV_RESULT_ACCEPTED
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        mc.velocity_setpoint(conn, vn, 0.0, 0.0)
        time.sleep(0.05)
    mc.velocity_setpoint(conn, vn, 0.0, 0.0)
    return time.monotonic()


def _time_to_leave_offboard(conn, t_last: float) -> tuple[float, int]:
    deadline = t_last + 4.0
    while time.monotonic() < deadline:
        hb = mc.recv(conn, "HEARTBEAT", 0.1)
        if hb is not None and hb.custom_mode != mc.OFFBOARD:
            return time.monotonic() - t_last, hb.custom_mode
    raise AssertionError("still in OFFBOARD 4 s after the last setpoint")


def test_loss_holds_position(sitl):
    h, link = sitl
    conn = mc.connect(h.ports.offboard)
    t_last = _offboard_then_stop(conn, 1.0)
    dt, mode = _time_to_leave_offboard(conn, t_last)
    assert 1.0 <= dt <= 1.5 and mode == mc.HOLD, (dt, mode)
    held = link.latest()
    time.sleep(10.0)
    end = link.latest()
    drift = math.dist(held.pos_ned_m[:2], end.pos_ned_m[:2])
    assert drift < 2.0 and abs(held.pos_ned_m[2] - end.pos_ned_m[2]) < 1.0, (held.pos_ned_m, end.pos_ned_m)
    assert end.mode == "hold" and end.armed
    conn.close()


def test_loss_lands_when_configured_live(sitl):
    h, link = sitl
    conn = mc.connect(h.ports.offboard)
    land = struct.unpack("<f", struct.pack("<i", 4))[0]
    conn.mav.param_set_send(conn.target_system, 1, b"COM_OBL_RC_ACT", land, C.MAV_PARAM_TYPE_INT32)
    assert mc.recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == "COM_OBL_RC_ACT") is not None
    t_last = _offboard_then_stop(conn, 0.0)
    dt, mode = _time_to_leave_offboard(conn, t_last)
    assert 1.0 <= dt <= 1.5 and mode == mc.LAND, (dt, mode)
    t = link.wait_truth(lambda t: t.vel_ned_m_s[2] > 1.0, 6.0)  # descending at MPC_Z_VEL_MAX_DN above 10 m
    assert t.mode == "land"
    conn.close()
