"""A pymavlink ground station on the signed GCS link: signing, parameters (list/set, live effect),
mode changes and refusals by COMMAND_LONG. One hovering SITL process for the module."""

import json
import secrets
import struct
import time

import pytest

from sitl.app.harness import SitlProcessHandle
from sitl.autopilot import PARAMS
from sitl.mavlink import client as mc
from sitl.mavlink.client import C


@pytest.fixture(scope="module")
def sitl(tmp_path_factory):
    key = secrets.token_bytes(32)
    d = tmp_path_factory.mktemp("gcs")
    (d / "key.hex").write_text(key.hex())
    stats = d / "stats.json"
    h = SitlProcessHandle("--no-camera", "--start-ned", "0", "0", "-20", "--signing-key", str(d / "key.hex"),
                          "--stats-out", str(stats))  # fmt: skip
    with h:
        yield h, key, stats
    h.stats = json.loads(stats.read_text())


def test_signing_refuses_unsigned_and_accepts_signed(sitl):
    h, key, _ = sitl
    unsigned = mc.connect(h.ports.gcs)
    ack = mc.command(unsigned, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout_s=1.5)
    assert ack is None  # refused: no acknowledgement to an unsigned command
    unsigned.close()
    signed = mc.connect(h.ports.gcs, key)
    ack = mc.command(signed, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack is not None and ack.result == C.MAV_RESULT_ACCEPTED
    assert mc.recv(signed, "AUTOPILOT_VERSION") is not None
    wrong = mc.connect(h.ports.gcs, secrets.token_bytes(32))
    assert (
        mc.command(wrong, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION, timeout_s=1.5)
        is None
    )
    wrong.close()
    signed.close()


def test_param_list_and_set_with_range_check(sitl):
    h, key, _ = sitl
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
    h, _, _ = sitl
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
    h, key, _ = sitl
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
    h, key, _ = sitl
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


def test_refused_commands_are_counted(sitl):
    """Runs last: the process's exit statistics count the signature refusals of the first test."""
    h, _, stats = sitl
    h.__exit__(None, None, None)
    rx = json.loads(stats.read_text())["links"]["gcs"]["rx"]
    assert rx.get("signature_rejected", 0) >= 2, rx
