"""The MAVLink links, one hovering SITL process for the module: a pymavlink ground station on the signed
GCS link (signing, parameters list/set with live effect, mode changes and refusals by COMMAND_LONG,
SET_MESSAGE_INTERVAL), then offboard loss on the offboard link: when setpoints stop the mode leaves
OFFBOARD after COM_OF_LOSS_T (1.0-1.5 s) and the vehicle holds position; with COM_OBL_RC_ACT set to land
(live, over the parameter protocol) it lands."""

import json
import math
import secrets
import struct
import time

import pytest

from msgs.sim import SimControlRequest, SimOp
from sitl.autopilot import PARAMS
from sitl.mavlink import client as mc
from sitl.mavlink.client import C
from tests.sitl_harness import SimLink, SitlProcessHandle


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    key = secrets.token_bytes(32)
    d = tmp_path_factory.mktemp("gcs")
    (d / "key.hex").write_text(key.hex())
    stats = d / "stats.json"
    h = SitlProcessHandle("--no-camera", "--start-ned", "0", "0", "-20", "--signing-key", str(d / "key.hex"),
                          "--stats-out", str(stats))  # fmt: skip
    with h:
        link = SimLink(h.ports.zenoh_endpoint)
        try:
            yield h, key, stats, link
        finally:
            link.close()


def test_signing_refuses_unsigned_and_accepts_signed(sitl):
    h, key, _, _ = sitl
    unsigned = mc.connect(h.ports.gcs)
    ack = mc.command(unsigned, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout_s=1.5)
    assert ack is None  # refused: no acknowledgement to an unsigned command
    unsigned.close()
    signed = mc.connect(h.ports.gcs, key)
    ack = mc.command(signed, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == C.MAV_RESULT_ACCEPTED
    assert mc.recv(signed, "AUTOPILOT_VERSION") is not None
    wrong = mc.connect(h.ports.gcs, secrets.token_bytes(32), trust_incoming=True)
    assert (
        mc.command(wrong, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout_s=1.5)
        is None
    )
    wrong.close()
    signed.close()


def test_param_list_and_set_with_range_check(sitl):
    h, key, _, _ = sitl
    gcs = mc.connect(h.ports.gcs, key)
    gcs.mav.param_request_list_send(gcs.target_system, 1)
    seen = {}
    deadline = time.monotonic() + 5
    while len(seen) < len(PARAMS) and time.monotonic() < deadline:
        m = mc.recv(gcs, "PARAM_VALUE", 1.0)
        if m is not None:
            seen[m.param_id] = m
    assert set(seen) == {p.name for p in PARAMS}
    assert all(m.param_count == len(PARAMS) for m in seen.values())
    gcs.mav.param_set_send(gcs.target_system, 1, b"MPC_XY_VEL_MAX", 1.0, C.MAV_PARAM_TYPE_REAL32)
    assert mc.recv(gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "MPC_XY_VEL_MAX").param_value == 1.0
    gcs.mav.param_set_send(gcs.target_system, 1, b"MPC_XY_VEL_MAX", 1000.0, C.MAV_PARAM_TYPE_REAL32)
    assert mc.recv(gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "MPC_XY_VEL_MAX").param_value == 1.0
    as_float = struct.unpack("<f", struct.pack("<i", 4))[0]  # INT32 travels bytewise (PX4)
    gcs.mav.param_set_send(gcs.target_system, 1, b"COM_OBL_RC_ACT", as_float, C.MAV_PARAM_TYPE_INT32)
    back = mc.recv(gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert struct.unpack("<i", struct.pack("<f", back.param_value))[0] == 4
    gcs.close()


def test_param_change_takes_effect_on_offboard_speed(sitl):
    """MPC_XY_VEL_MAX was set to 1 m/s above: a 5 m/s offboard command flies at 1 m/s."""
    h, _, _, _ = sitl
    off = mc.connect(h.ports.offboard)
    for _ in range(10):
        mc.velocity_setpoint(off, 5.0, 0.0, 0.0)
        time.sleep(0.05)
    assert mc.set_mode(off, 6).result == C.MAV_RESULT_ACCEPTED
    speeds = []
    t_end = time.monotonic() + 6.0
    while time.monotonic() < t_end:
        mc.velocity_setpoint(off, 5.0, 0.0, 0.0)
        m = mc.recv(off, "LOCAL_POSITION_NED", 0.05)
        if m is not None:
            speeds.append(m.vx)
    assert 0.8 <= max(speeds[-20:]) <= 1.1, speeds[-20:]
    assert mc.set_mode(off, 4, 3).result == C.MAV_RESULT_ACCEPTED
    off.close()


def test_mode_change_and_refusals_by_command_long(sitl):
    h, key, _, _ = sitl
    gcs = mc.connect(h.ports.gcs, key)
    assert mc.set_mode(gcs, 4, 3).result == C.MAV_RESULT_ACCEPTED
    assert mc.recv(gcs, "HEARTBEAT", cond=lambda m: m.custom_mode == mc.HOLD) is not None
    assert mc.set_mode(gcs, 4, 4).result == C.MAV_RESULT_DENIED  # AUTO.MISSION is not flown here
    assert mc.set_mode(gcs, 6).result == C.MAV_RESULT_TEMPORARILY_REJECTED  # offboard without a stream
    assert mc.command(gcs, 31999).result == C.MAV_RESULT_UNSUPPORTED
    assert mc.command(gcs, C.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == C.MAV_RESULT_DENIED  # in the air
    ack = mc.command(gcs, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == C.MAV_RESULT_ACCEPTED and mc.recv(gcs, "HOME_POSITION") is not None
    assert mc.set_mode(gcs, 4, 6).result == C.MAV_RESULT_ACCEPTED
    assert mc.recv(gcs, "HEARTBEAT", cond=lambda m: m.custom_mode == mc.LAND) is not None
    gcs.close()


def test_set_message_interval_changes_the_rate(sitl):
    h, key, _, _ = sitl
    gcs = mc.connect(h.ports.gcs, key)

    def rate(name: str, window_s: float = 2.0) -> float:
        t0, n = time.monotonic(), 0
        while time.monotonic() - t0 < window_s:
            n += mc.recv(gcs, name, 0.1) is not None
        return n / window_s

    assert 25.0 <= rate("ATTITUDE") <= 35.0  # configured 30 Hz
    ack = mc.command(gcs, C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_ATTITUDE, 200_000)  # 5 Hz
    assert ack.result == C.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    assert 3.5 <= rate("ATTITUDE") <= 6.5
    assert (
        mc.command(gcs, C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_ATTITUDE, 0).result
        == C.MAV_RESULT_ACCEPTED
    )
    time.sleep(0.3)
    assert rate("ATTITUDE") >= 25.0  # 0 = back to the default
    gcs.close()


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


def _set_int_param(conn, name: bytes, value: int) -> None:
    conn.mav.param_set_send(conn.target_system, 1, name, struct.unpack("<f", struct.pack("<i", value))[0],
                            C.MAV_PARAM_TYPE_INT32)  # fmt: skip
    assert mc.recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == name.decode()) is not None


def test_offboard_loss_holds_position(sitl):
    h, _, _, link = sitl
    assert link.control(SimControlRequest(SimOp.RESET, start_ned_m=(0.0, 0.0, -25.0))).ok
    conn = mc.connect(h.ports.offboard)
    _set_int_param(conn, b"COM_OBL_RC_ACT", 0)
    conn.mav.param_set_send(conn.target_system, 1, b"MPC_XY_VEL_MAX", 12.0, C.MAV_PARAM_TYPE_REAL32)
    t_last = _offboard_then_stop(conn, link, 1.0)
    dt, mode = _time_to_leave_offboard(conn, link, t_last)
    assert 1.0 <= dt <= 1.5 and mode == mc.HOLD, (dt, mode)
    held = link.latest()
    end = link.wait_truth(lambda t: t.t_s >= held.t_s + 10.0, 30.0)  # 10 s of sim time
    drift = math.dist(held.pos_ned_m[:2], end.pos_ned_m[:2])
    assert drift < 2.0 and abs(held.pos_ned_m[2] - end.pos_ned_m[2]) < 1.0, (held.pos_ned_m, end.pos_ned_m)
    assert end.mode == "hold" and end.armed
    conn.close()


def test_offboard_loss_lands_when_configured_live(sitl):
    h, _, _, link = sitl
    conn = mc.connect(h.ports.offboard)
    _set_int_param(conn, b"COM_OBL_RC_ACT", 4)
    t_last = _offboard_then_stop(conn, link, 0.0)
    dt, mode = _time_to_leave_offboard(conn, link, t_last)
    assert 1.0 <= dt <= 1.5 and mode == mc.LAND, (dt, mode)
    t = link.wait_truth(lambda t: t.vel_ned_m_s[2] > 1.0, 6.0)  # descending at MPC_Z_VEL_MAX_DN above 10 m
    assert t.mode == "land"
    conn.close()


def test_refused_commands_are_counted(sitl):
    """Runs last: the process's exit statistics count the signature refusals of the first test."""
    h, _, stats, _ = sitl
    h.__exit__(None, None, None)
    rx = json.loads(stats.read_text())["links"]["gcs"]["rx"]
    assert rx.get("signature_rejected", 0) >= 2, rx
