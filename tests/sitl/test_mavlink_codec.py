"""MAVLink encoding details MAVSDK depends on: heartbeat mode word, offboard type masks and frames,
bytewise INT32 parameters, telemetry units (lat/lon 1e7 deg, mm, cm/s), stream scheduling."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as C

from sitl.autopilot import FlightMode, LandedState, ParamType, SetpointKind
from sitl.mavlink import telemetry
from sitl.mavlink.endpoint import decode_param_value, decode_setpoint, encode_param_value

MAV = C.MAVLink(None, 1, 1)
HOME = telemetry.Home(37.0, -122.0, 10.0)


def _target(frame, mask, pos=(0, 0, 0), vel=(0, 0, 0), yaw=0.0, yaw_rate=0.0):
    return MAV.set_position_target_local_ned_encode(0, 1, 1, frame, mask, *pos, *vel, 0, 0, 0, yaw, yaw_rate)


def test_heartbeat_mode_word_and_armed_flag():
    hb = telemetry.heartbeat(MAV, 20, True, FlightMode.OFFBOARD)
    assert hb.autopilot == C.MAV_AUTOPILOT_PX4 and hb.custom_mode == 6 << 16
    assert hb.base_mode & C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and hb.base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED
    assert not telemetry.heartbeat(MAV, 20, False, FlightMode.HOLD).base_mode & C.MAV_MODE_FLAG_SAFETY_ARMED


def test_mavsdk_type_masks_decode_to_the_right_setpoints():
    ned = decode_setpoint(_target(C.MAV_FRAME_LOCAL_NED, 2503, vel=(2, 0, 0), yaw=0.5))
    assert ned.kind is SetpointKind.VEL_NED and ned.vec == (2, 0, 0) and ned.yaw_rad == 0.5
    assert math.isnan(ned.yaw_rate_rad_s)
    body = decode_setpoint(_target(C.MAV_FRAME_BODY_NED, 1479, vel=(1, 0, 0), yaw_rate=0.2))
    assert body.kind is SetpointKind.VEL_BODY and math.isnan(body.yaw_rad)
    assert body.yaw_rate_rad_s == pytest.approx(0.2)
    pos = decode_setpoint(_target(C.MAV_FRAME_LOCAL_NED, 2552, pos=(5, 6, -7)))
    assert pos.kind is SetpointKind.POS_NED and pos.vec == (5, 6, -7)
    assert decode_setpoint(_target(C.MAV_FRAME_BODY_NED, 2552, pos=(5, 6, -7))) is None  # body offsets: no
    assert decode_setpoint(_target(C.MAV_FRAME_LOCAL_NED, 0xFFF)) is None  # nothing used


def test_int32_parameters_travel_bytewise():
    wire = encode_param_value(4, ParamType.INT32)
    assert wire != 4.0 and decode_param_value(wire, int(ParamType.INT32)) == 4.0
    assert encode_param_value(1.5, ParamType.REAL32) == 1.5


def test_global_position_units():
    snap = telemetry.Snapshot(
        1.5, np.array([111.32, 0.0, -20.0]), np.array([1.0, -2.0, 0.5]), np.array([1.0, 0, 0, 0]),
        np.array([0.0, 0.0, math.pi / 2]), np.zeros(3), 18.8, True, FlightMode.HOLD, LandedState.IN_AIR,
    )  # fmt: skip
    g = telemetry.build("GLOBAL_POSITION_INT", MAV, snap, HOME)
    assert g.time_boot_ms == 1500 and g.relative_alt == 20_000 and g.alt == 30_000
    assert g.lat == pytest.approx(37.001e7, abs=2) and g.lon == int(-122.0e7)
    assert (g.vx, g.vy, g.vz) == (100, -200, 50) and g.hdg == 9000
    d = telemetry.build("DISTANCE_SENSOR", MAV, snap, HOME)
    assert d.current_distance == 1880 and d.orientation == C.MAV_SENSOR_ROTATION_PITCH_270
    s = telemetry.build("SYS_STATUS", MAV, snap, HOME)
    assert (
        s.onboard_control_sensors_health & C.MAV_SYS_STATUS_SENSOR_GPS
        and s.onboard_control_sensors_health & 0x10000000
    )


def test_stream_schedule_rates_and_interval_changes():
    sched = telemetry.StreamSchedule({"ATTITUDE": 30.0, "SYS_STATUS": 5.0, "BATTERY_STATUS": 0.0})
    sent = {"ATTITUDE": 0, "SYS_STATUS": 0, "BATTERY_STATUS": 0}
    for k in range(400):  # 2 s at 200 Hz
        for name in sched.due(k * 0.005):
            sent[name] += 1
    assert sent["ATTITUDE"] in (59, 60, 61) and sent["SYS_STATUS"] in (10, 11) and sent["BATTERY_STATUS"] == 0
    sched.set_interval("BATTERY_STATUS", 0.5)
    n = sum("BATTERY_STATUS" in sched.due(2.0 + k * 0.005) for k in range(400))
    assert n in (4, 5)
