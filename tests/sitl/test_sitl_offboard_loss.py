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


def _offboard_then_stop(conn, link: SimLink, vn: float) -> float:
    """Stream a velocity for 2 s in offboard, stop; returns the sim time of the last setpoint."""
    for _ in range(10):
        mc.velocity_setpoint(conn, vn, 0.0, 0.0)
        time.sleep(0.05)
    assert mc.set_mode(conn, 6).result == C.MAV_RESULT_ACCEPTED
    t_end = time.monotonic() + 2.0
    while time.monotonic() < t_end:
        mc.velocity_setpoint(conn, vn, 0.0, 0.0)
        time.sleep(0.05)
    t_sim = link.latest().t_s  # at or before the sim time the last setpoint arrives
    mc.velocity_setpoint(conn, vn, 0.0, 0.0)
    return t_sim


def _time_to_leave_offboard(conn, link: SimLink, t_last_sim: float) -> tuple[float, int]:
    """Sim seconds from the last setpoint to the mode change (truth at 20 Hz: +0.05 s at most), and the
    mode the next heartbeats report. Sim time, not wall: a loaded machine may run realtime slowly."""
    changed = link.wait_truth(lambda t: t.mode != "offboard", 10.0)
    hb = mc.recv(conn, "HEARTBEAT", 3.0, cond=lambda m: m.custom_mode != mc.OFFBOARD)
    assert hb is not None, "heartbeats still report OFFBOARD"
    return changed.t_s - t_last_sim, hb.custom_mode


def test_loss_holds_position(sitl):
    h, link = sitl
    conn = mc.connect(h.ports.offboard)
    t_last = _offboard_then_stop(conn, link, 1.0)
    dt, mode = _time_to_leave_offboard(conn, link, t_last)
    assert 1.0 <= dt <= 1.5 and mode == mc.HOLD, (dt, mode)
    held = link.latest()
    end = link.wait_truth(lambda t: t.t_s >= held.t_s + 10.0, 30.0)  # 10 s of sim time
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
    t_last = _offboard_then_stop(conn, link, 0.0)
    dt, mode = _time_to_leave_offboard(conn, link, t_last)
    assert 1.0 <= dt <= 1.5 and mode == mc.LAND, (dt, mode)
    t = link.wait_truth(lambda t: t.vel_ned_m_s[2] > 1.0, 6.0)  # descending at MPC_Z_VEL_MAX_DN above 10 m
    assert t.mode == "land"
    conn.close()
