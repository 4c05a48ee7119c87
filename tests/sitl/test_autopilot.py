"""Autopilot mode machine, limits, failsafes and land detector, driven with synthetic vehicle views."""

import math

import numpy as np
import pytest

from sitl.autopilot import (
    Autopilot,
    FlightMode,
    LandedState,
    OffboardSetpoint,
    ParamError,
    ParamStore,
    Result,
    SetpointKind,
    VehicleView,
    decode_custom_mode,
    mode_from_px4,
)


def view(t, pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), yaw=0.0, on_ground=True):
    pos = np.array(pos, float)
    return VehicleView(t, pos, np.array(vel, float), yaw, np.zeros(3), on_ground, max(-pos[2], 0.0))


def hovering(ap, t=0.0, pos=(0.0, 0.0, -20.0)):
    ap.reset_hover(view(t, pos, on_ground=False))
    return view(t, pos, on_ground=False)


def test_custom_mode_encoding_matches_px4():
    assert FlightMode.OFFBOARD.custom_mode == 6 << 16
    assert FlightMode.HOLD.custom_mode == (4 << 16) | (3 << 24)
    assert FlightMode.LAND.custom_mode == (4 << 16) | (6 << 24)
    assert decode_custom_mode(FlightMode.TAKEOFF.custom_mode) == (4, 2)
    assert mode_from_px4(4, 0) is FlightMode.HOLD
    assert mode_from_px4(4, 4) is None  # mission: not flown here


def test_params_validate_and_name_the_field():
    p = ParamStore()
    assert p["COM_OF_LOSS_T"] == 1.0
    with pytest.raises(ParamError, match="MPC_XY_VEL_MAX"):
        p.set("MPC_XY_VEL_MAX", 1e6)
    with pytest.raises(ParamError, match="COM_OBL_RC_ACT"):
        p.set("COM_OBL_RC_ACT", 3)
    with pytest.raises(ParamError, match="unknown"):
        p.set("NOPE", 1)


def test_arm_on_ground_and_preflight_auto_disarm():
    ap = Autopilot(ParamStore())
    assert ap.arm(view(0.0))[0] is Result.ACCEPTED and ap.armed
    assert ap.step(view(5.0)).motors_on == 0.0  # armed on the ground in Hold: idle
    ap.step(view(10.1))
    assert not ap.armed  # COM_DISARM_PRFLT = 10 s


def test_takeoff_climbs_at_tko_speed_then_holds():
    ap = Autopilot(ParamStore())
    ap.arm(view(0.0))
    assert ap.takeoff(view(0.0), None)[0] is Result.ACCEPTED
    t = ap.step(view(2.0, on_ground=False))
    assert t.pos_ned_m[2] == pytest.approx(-3.0) and t.vel_ned_m_s[2] == pytest.approx(-1.5)
    assert ap.landed_state() is LandedState.TAKEOFF
    ap.step(view(8.0, pos=(0, 0, -9.8), on_ground=False))
    assert ap.mode is FlightMode.HOLD and ap.landed_state() is LandedState.IN_AIR


def test_offboard_needs_stream_and_velocity_is_limited():
    ap = Autopilot(ParamStore())
    v = hovering(ap)
    assert ap.set_mode(FlightMode.OFFBOARD, v)[0] is Result.TEMPORARILY_REJECTED
    ap.offboard_setpoint(OffboardSetpoint(SetpointKind.VEL_NED, (100.0, 0.0, 50.0), yaw_rad=0.5), 0.0)
    assert ap.set_mode(FlightMode.OFFBOARD, v)[0] is Result.ACCEPTED
    t = ap.step(view(0.1, (0, 0, -20), on_ground=False))
    assert t.vel_ned_m_s[0] == pytest.approx(12.0) and t.vel_ned_m_s[2] == pytest.approx(1.5)
    assert t.yaw_rad == 0.5 and t.yaw_hold == 1.0 and not t.pos_hold.any()


def test_body_velocity_is_rotated_by_heading():
    ap = Autopilot(ParamStore())
    hovering(ap)
    ap.offboard_setpoint(OffboardSetpoint(SetpointKind.VEL_BODY, (2.0, 0.0, 0.0), yaw_rate_rad_s=0.1), 0.0)
    ap.set_mode(FlightMode.OFFBOARD, view(0.0, on_ground=False))
    t = ap.step(view(0.1, (0, 0, -20), yaw=math.pi / 2, on_ground=False))
    assert t.vel_ned_m_s[:2] == pytest.approx([0.0, 2.0], abs=1e-9)
    assert t.yaw_hold == 0.0 and t.yaw_rate_rad_s == pytest.approx(0.1)


def test_nan_and_absurd_setpoints_are_refused():
    ap = Autopilot(ParamStore())
    assert not ap.offboard_setpoint(OffboardSetpoint(SetpointKind.VEL_NED, (math.nan, 0.0, 0.0)), 0.0)
    assert not ap.offboard_setpoint(OffboardSetpoint(SetpointKind.POS_NED, (1e9, 0.0, 0.0)), 0.0)
    assert ap.counters["setpoints_rejected"] == 2


@pytest.mark.parametrize(("action", "expect"), [(0, FlightMode.HOLD), (4, FlightMode.LAND)])
def test_offboard_loss_failsafe_after_com_of_loss_t(action, expect):
    params = ParamStore({"COM_OBL_RC_ACT": action})
    ap = Autopilot(params)
    hovering(ap)
    ap.offboard_setpoint(OffboardSetpoint(SetpointKind.VEL_NED, (1.0, 0.0, 0.0)), 0.0)
    ap.set_mode(FlightMode.OFFBOARD, view(0.0, on_ground=False))
    ap.step(view(0.99, (1, 0, -20), on_ground=False))
    assert ap.mode is FlightMode.OFFBOARD
    ap.step(view(1.01, (1, 0, -20), on_ground=False))
    assert ap.mode is expect
    assert ap.step(view(1.02, (1, 0, -20), on_ground=False)).pos_ned_m[:2] == pytest.approx([1.0, 0.0])


def test_land_descends_then_detects_landing_and_disarms():
    params = ParamStore()
    ap = Autopilot(params)
    hovering(ap, pos=(3.0, 4.0, -30.0))
    ap.land(view(0.0, (3, 4, -30), on_ground=False))
    high = ap.step(view(0.1, (3, 4, -30), on_ground=False))
    low = ap.step(view(0.2, (3, 4, -2), on_ground=False))
    assert high.vel_ned_m_s[2] == pytest.approx(1.5) and low.vel_ned_m_s[2] == pytest.approx(0.7)
    assert list(high.pos_hold) == [1, 1, 0] and high.pos_ned_m[:2] == pytest.approx([3, 4])
    ap.step(view(10.0, (3, 4, 0), on_ground=True))
    ap.step(view(10.9, (3, 4, 0), on_ground=True))
    assert not ap.landed
    ap.step(view(11.0, (3, 4, 0), on_ground=True))
    assert ap.landed and ap.armed and ap.landed_state() is LandedState.ON_GROUND
    ap.step(view(13.0, (3, 4, 0), on_ground=True))
    assert not ap.armed  # COM_DISARM_LAND = 2 s


def test_moving_on_ground_is_not_landed_and_disarm_in_air_refused():
    ap = Autopilot(ParamStore())
    hovering(ap)
    assert ap.disarm(view(0.0, on_ground=False))[0] is Result.DENIED
    for k in range(30):
        ap.step(view(0.1 * k, vel=(0, 0, 0.5), on_ground=True))
    assert not ap.landed


def _land_and_auto_disarm(ap, t0=0.0):
    """Hover, land, touch down; returns the sim time of the auto-disarm (COM_DISARM_LAND after landing)."""
    hovering(ap, t0, (0.0, 0.0, -10.0))
    ap.land(view(t0, (0, 0, -10), on_ground=False))
    for k in range(1, 60):  # airborne for 6 s
        ap.step(view(t0 + 0.1 * k, (0, 0, -10 + 0.1 * k), vel=(0, 0, 1.0), on_ground=False))
    t = t0 + 6.0
    while ap.armed:
        t = round(t + 0.1, 6)
        ap.step(view(t, (0, 0, 0), on_ground=True))
    return t


def test_arm_after_auto_disarm_is_temporarily_rejected_until_health_returns():
    ap = Autopilot(ParamStore({"SIM_DISARM_HLTH": 3.0}))
    t_disarm = _land_and_auto_disarm(ap)
    result, why = ap.arm(view(t_disarm + 0.1))
    assert (
        result is Result.TEMPORARILY_REJECTED and why == "Arming denied: Resolve system health failures first"
    )
    assert ap.health.failures(t_disarm + 2.9) and not ap.armed
    assert ap.arm(view(t_disarm + 3.0))[0] is Result.ACCEPTED  # health back after SIM_DISARM_HLTH
    plain = Autopilot(ParamStore())  # off by default: our SITL arms at once, as before
    t2 = _land_and_auto_disarm(plain)
    assert plain.arm(view(t2 + 0.1))[0] is Result.ACCEPTED


def test_arm_refused_while_the_mission_computer_link_is_lost():
    ap = Autopilot(ParamStore({"COM_OBC_LOSS_T": 2.0}))
    h = ap.health
    assert not h.check_onboard(100.0)  # never seen: nothing to lose (PX4 alike)
    h.on_onboard_heartbeat(100.0)
    assert not h.check_onboard(101.9)
    assert h.check_onboard(102.1) and not h.check_onboard(103.0)  # announced once
    assert ap.arm(view(0.0))[0] is Result.TEMPORARILY_REJECTED
    assert h.on_onboard_heartbeat(104.0)  # back
    assert ap.arm(view(0.1))[0] is Result.ACCEPTED


def test_altitude_estimate_drifts_only_while_airborne():
    ap = Autopilot(ParamStore({"SIM_Z_DRIFT": -0.02}))
    _land_and_auto_disarm(ap)
    flown = ap.health.alt_bias_m
    assert -0.02 * 7.1 <= flown <= -0.02 * 6.0  # 6 s descending + the land detector's 1 s
    for k in range(50):  # standing on the ground: the bias stays
        ap.step(view(100.0 + 0.1 * k, (0, 0, 0), on_ground=True))
    assert ap.health.alt_bias_m == flown
    ap.reset_ground(view(200.0))
    assert ap.health.alt_bias_m == 0.0


def test_sys_status_shows_the_link_loss_but_not_the_arming_time_failure():
    ap = Autopilot(ParamStore({"SIM_DISARM_HLTH": 5.0, "COM_OBC_LOSS_T": 1.0}))
    t = _land_and_auto_disarm(ap)
    assert ap.health.failures(t + 0.1) and not ap.health.reported_failures()
    ap.health.on_onboard_heartbeat(0.0)
    ap.health.check_onboard(2.0)
    assert ap.health.reported_failures() == ["mission computer link lost"]
