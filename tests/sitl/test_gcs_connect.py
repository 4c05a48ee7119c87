"""What QGroundControl (and MAVProxy) ask a PX4 at connect, asked of a real SITL process with pymavlink:
heartbeat, AUTOPILOT_VERSION, the parameter protocol, the mission protocol for
mission, fence and rally, and home. Each answer is checked as PX4 gives it (docs/aircraft.md)."""

import time

import pytest

from sitl.autopilot import PARAMS
from sitl.mavlink import client as mc
from sitl.mavlink.client import C
from tests.sitl_harness import SitlProcessHandle


@pytest.fixture(scope="module")
def gcs():
    with SitlProcessHandle("--no-camera") as h:
        conn = mc.connect(h.ports.gcs)
        try:
            yield conn
        finally:
            conn.close()


def test_heartbeat_says_px4_with_custom_modes(gcs):
    hb = mc.recv(gcs, "HEARTBEAT")
    assert hb.autopilot == C.MAV_AUTOPILOT_PX4 and hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.base_mode & C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert hb.custom_mode >> 16 & 0xFF in (3, 4, 6)  # POSCTL, AUTO.*, OFFBOARD


def test_autopilot_version_on_request(gcs):
    for cmd, param in ((C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
                       (C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)):  # fmt: skip
        assert mc.command(gcs, cmd, param).result == C.MAV_RESULT_ACCEPTED
        v = mc.recv(gcs, "AUTOPILOT_VERSION")
        assert v.capabilities & C.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        assert v.capabilities & C.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE  # QGC's INT32 decoding
        assert (v.flight_sw_version >> 24, v.flight_sw_version >> 16 & 0xFF) == (1, 15)


def test_parameter_protocol_list_read_by_name_and_index(gcs):
    gcs.mav.param_request_list_send(gcs.target_system, 1)
    seen = {}
    deadline = time.monotonic() + 5
    while len(seen) < len(PARAMS) and time.monotonic() < deadline:
        m = mc.recv(gcs, "PARAM_VALUE", 1.0)
        if m is not None:
            seen[m.param_id] = m
    assert set(seen) == {p.name for p in PARAMS}
    assert sorted(m.param_index for m in seen.values()) == list(range(len(PARAMS)))
    assert {m.param_count for m in seen.values()} == {len(PARAMS)}
    gcs.mav.param_request_read_send(gcs.target_system, 1, b"MIS_TAKEOFF_ALT", -1)
    by_name = mc.recv(gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert by_name.param_value == seen["MIS_TAKEOFF_ALT"].param_value
    gcs.mav.param_request_read_send(gcs.target_system, 1, b"", by_name.param_index)
    by_index = mc.recv(gcs, "PARAM_VALUE", cond=lambda m: m.param_index == by_name.param_index)
    assert by_index.param_id == "MIS_TAKEOFF_ALT"


@pytest.mark.parametrize(
    "mission_type", [C.MAV_MISSION_TYPE_MISSION, C.MAV_MISSION_TYPE_FENCE, C.MAV_MISSION_TYPE_RALLY]
)
def test_mission_request_list_is_answered_with_an_empty_count(gcs, mission_type):
    gcs.mav.mission_request_list_send(gcs.target_system, 1, mission_type)
    count = mc.recv(gcs, "MISSION_COUNT", cond=lambda m: m.mission_type == mission_type)
    assert count is not None and count.count == 0
    assert count.target_system == 255  # addressed back to the asking GCS


def test_mission_clear_accepted_and_upload_refused(gcs):
    gcs.mav.mission_clear_all_send(gcs.target_system, 1, C.MAV_MISSION_TYPE_MISSION)
    assert mc.recv(gcs, "MISSION_ACK").type == C.MAV_MISSION_ACCEPTED
    gcs.mav.mission_count_send(gcs.target_system, 1, 3, C.MAV_MISSION_TYPE_MISSION)
    assert mc.recv(gcs, "MISSION_ACK").type == C.MAV_MISSION_UNSUPPORTED


def test_home_position_on_request_at_the_pad(gcs):
    for cmd, args in ((C.MAV_CMD_REQUEST_MESSAGE, (C.MAVLINK_MSG_ID_HOME_POSITION,)),
                      (C.MAV_CMD_GET_HOME_POSITION, ())):  # fmt: skip
        assert mc.command(gcs, cmd, *args).result == C.MAV_RESULT_ACCEPTED
        home = mc.recv(gcs, "HOME_POSITION")
        assert (home.x, home.y, home.z) == (0.0, 0.0, 0.0) and home.latitude != 0


def test_sys_status_reports_a_healthy_geofence(gcs):
    """MAVProxy and QGC announce "fence breach" when the geofence component is not healthy."""
    s = mc.recv(gcs, "SYS_STATUS")
    bit = C.MAV_SYS_STATUS_GEOFENCE
    assert s.onboard_control_sensors_present & bit and s.onboard_control_sensors_health & bit
