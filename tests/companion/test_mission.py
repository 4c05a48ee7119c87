import math

import numpy as np
import pytest

from companion.config import ControlConfig, MissionConfig
from companion.control import Intrinsics, euler_to_quat, ned_to_pixel
from companion.mission import Action, Mission, Perception, VehicleView
from companion.tracking import Track
from msgs import CompanionPhase as Phase

K = Intrinsics(224.0, 224.0, 224.0, 224.0, 448, 448)
Q = euler_to_quat(0.0, 0.0, math.radians(20))


def pad_track(pos_ned, half=5.0, coasting=0):
    corners = [np.array([dx, dy, 0.0]) - pos_ned for dx in (-half, half) for dy in (-half, half)]
    uv = np.array([ned_to_pixel(c, K, Q) for c in corners])
    box = (uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max())
    return Track(1, tuple(float(b) for b in box), 0.9, None, True, coasting)


def view(t, pos, **kw):
    kw.setdefault("height_m", -pos[2])
    return VehicleView(t_s=t, q_wxyz=Q, pos_ned_m=np.asarray(pos, float), **kw)


def seen(pos, coasting=0):
    return Perception(
        frame=True,
        camera_stale=False,
        target=pad_track(np.asarray(pos, float), coasting=coasting),
        intrinsics=K,
    )


NOTHING = Perception(frame=True, camera_stale=False, intrinsics=K)
STALE = Perception(frame=False, camera_stale=True)


def mission(control: dict | None = None, **kw):
    return Mission(MissionConfig(**kw), ControlConfig(**(control or {})))


def test_every_phase_has_a_handler():
    assert set(Mission.HANDLERS) == set(Phase)


def test_happy_path_from_hover_to_done():
    m = mission(auto_land=True)
    pos = np.array([6.0, -4.0, -40.0])
    d = m.step(view(0.0, pos, healthy=False), NOTHING, 0.1)
    assert d.phase is Phase.WAIT_HEALTH and d.vel_ned_m_s is None
    d = m.step(view(0.1, pos), NOTHING, 0.1)
    assert d.phase is Phase.HOLD
    d = m.step(view(0.2, pos), NOTHING, 0.1)
    assert d.phase is Phase.ACQUIRE and d.actions == (Action.START_OFFBOARD,)
    np.testing.assert_allclose(d.vel_ned_m_s, 0.0)  # the setpoint that goes out before offboard start
    t, phases = 0.3, []
    while m.phase is not Phase.FINAL and t < 200:
        d = m.step(view(t, pos, offboard=True), seen(pos), 0.1)
        phases.append(d.phase)
        pos = pos + d.vel_ned_m_s * 0.1  # a perfect velocity follower
        t += 0.1
    assert Phase.TRACK in phases and m.phase is Phase.FINAL
    assert np.linalg.norm(pos[:2]) < 1.0
    while m.phase is Phase.FINAL:
        d = m.step(view(t, pos, offboard=True, range_m=-pos[2]), STALE, 0.1)  # no camera needed now
        if d.vel_ned_m_s is not None:
            assert d.vel_ned_m_s[2] > 0
            pos = pos + d.vel_ned_m_s * 0.1
        t += 0.1
    assert d.actions == (Action.LAND,) and -pos[2] <= MissionConfig().touchdown_range_m + 0.1
    d = m.step(view(t, pos, on_ground=True, armed=False, in_air=False), NOTHING, 0.1)
    assert d.phase is Phase.DONE


def test_on_the_ground_it_arms_and_takes_off_then_holds():
    m = mission(takeoff_height_m=20.0)
    d = m.step(view(0.0, [0, 0, 0], armed=False, in_air=False, on_ground=True), NOTHING, 0.1)
    assert d.phase is Phase.TAKEOFF and d.actions == (Action.ARM, Action.TAKEOFF)
    assert m.step(view(5.0, [0, 0, -10]), NOTHING, 0.1).phase is Phase.TAKEOFF
    assert m.step(view(9.0, [0, 0, -19.5]), NOTHING, 0.1).phase is Phase.HOLD
    assert m.step(view(9.1, [0, 0, -19.5]), NOTHING, 0.1).phase is Phase.HOLD  # no landing until asked
    m.request_land()
    assert m.step(view(9.2, [0, 0, -19.5]), NOTHING, 0.1).actions == (Action.START_OFFBOARD,)


def in_track(m, pos):
    m.request_land()
    for t in (0.0, 0.1, 0.2):
        m.step(view(t, pos, offboard=True), seen(pos), 0.1)
    assert m.phase is Phase.TRACK


def test_target_lost_holds_then_climbs_to_reacquire():
    m = mission(lost_after_s=1.0, acquire_hold_s=2.0, search_speed_m_s=1.0)
    pos = np.array([3.0, 0.0, -40.0])
    in_track(m, pos)
    d = m.step(view(0.3, pos, offboard=True), seen(pos, coasting=1), 0.1)  # coasting is not a measurement
    assert d.phase is Phase.TRACK and d.reason == "target unseen"
    t = 0.4
    while m.phase is Phase.TRACK:
        d = m.step(view(t, pos, offboard=True), NOTHING, 0.1)
        t += 0.1
    assert d.reason == "target lost" and t - 0.2 > 1.0
    for _ in range(40):  # hold (stop) first, then climb
        d = m.step(view(t, pos, offboard=True), NOTHING, 0.1)
        t += 0.1
    assert d.phase is Phase.ACQUIRE and d.reason == "searching" and d.vel_ned_m_s[2] < 0
    assert np.linalg.norm(d.vel_ned_m_s[:2]) < 1e-9
    d = m.step(view(t, pos, offboard=True), seen(pos), 0.1)
    assert d.phase is Phase.TRACK


def test_search_from_the_top_of_the_box_descends_to_the_search_height_and_holds():
    m = mission(
        {"max_descent_speed_m_s": 2.0},
        auto_land=True,
        acquire_hold_s=2.0,
        search_height_m=60.0,
        search_speed_m_s=1.5,
    )
    pos = np.array([9.0, -3.0, -119.0])
    m.step(view(0.0, pos), NOTHING, 0.1)
    m.step(view(0.1, pos), NOTHING, 0.1)
    assert m.phase is Phase.ACQUIRE
    t, vz = 0.2, []
    while t < 120.0:
        d = m.step(view(t, pos, offboard=True), NOTHING, 0.1)
        assert d.phase is Phase.ACQUIRE and np.linalg.norm(d.vel_ned_m_s[:2]) < 1e-9
        if t < 2.0:
            assert d.vel_ned_m_s[2] <= 1e-9 and d.reason is None  # the hold first: nothing seen yet
        vz.append(d.vel_ned_m_s[2])
        pos = pos + d.vel_ned_m_s * 0.1
        t += 0.1
    assert max(vz) == pytest.approx(1.5, abs=1e-6)  # down (NED +z) at the search speed, never faster
    assert abs(-pos[2] - 60.0) <= MissionConfig().search_height_tol_m + 0.2  # and it stays there
    assert abs(d.vel_ned_m_s[2]) < 1e-6 and d.reason is None
    d = m.step(view(t, pos, offboard=True), seen(pos), 0.1)
    assert d.phase is Phase.TRACK


def test_camera_stale_holds_and_resumes():
    m = mission()
    pos = np.array([3.0, 0.0, -40.0])
    in_track(m, pos)
    for k in range(20):
        d = m.step(view(1.0 + 0.1 * k, pos, offboard=True), STALE, 0.1)
    assert d.phase is Phase.FAILSAFE_HOLD and d.reason == "camera stale"
    np.testing.assert_allclose(d.vel_ned_m_s, 0.0, atol=1e-9)  # stopped (rate limit has run out)
    d = m.step(
        view(3.0, pos, offboard=True), Perception(frame=True, camera_stale=False, detector_ok=False), 0.1
    )
    assert d.phase is Phase.FAILSAFE_HOLD and d.reason == "detector error"
    d = m.step(view(3.1, pos, offboard=True), seen(pos), 0.1)
    assert d.phase is Phase.TRACK and d.vel_ned_m_s[0] < 0  # the pad is south: fly south


def test_link_lost_waits_and_resumes_the_landing():
    m = mission()
    pos = np.array([3.0, 0.0, -40.0])
    in_track(m, pos)
    d = m.step(view(1.0, pos, connected=False), STALE, 0.1)
    assert d.phase is Phase.WAIT_LINK and d.vel_ned_m_s is None
    m.step(view(5.0, pos), NOTHING, 0.1)  # back: the autopilot is in Hold after its offboard failsafe
    d = m.step(view(5.1, pos), NOTHING, 0.1)
    assert d.phase is Phase.ACQUIRE and d.actions == (Action.START_OFFBOARD,)


def test_abort_and_pilot_takeover():
    m = mission()
    pos = np.array([3.0, 0.0, -40.0])
    in_track(m, pos)
    m.request_abort()
    d = m.step(view(1.0, pos, offboard=True), seen(pos), 0.1)
    assert d.phase is Phase.ABORTED and d.actions == (Action.STOP_OFFBOARD,)
    assert m.step(view(1.1, pos), seen(pos), 0.1).phase is Phase.ABORTED
    in_track(m, pos)
    d = m.step(view(2.0, pos, offboard=False), seen(pos), 0.1)  # the pilot switched to another mode
    assert d.phase is Phase.ABORTED and "left offboard" in d.reason


def test_aligned_below_the_handover_height_descends_on_the_estimate_not_the_detector():
    m = mission(final_handover_height_m=20.0)
    high = np.array([0.5, 0.3, -28.0])
    in_track(m, high)
    assert m.step(view(0.3, high, offboard=True), seen(high), 0.1).phase is Phase.TRACK  # above: tracking
    low = np.array([0.5, 0.3, -19.5])
    d = m.step(view(0.4, low, offboard=True, range_m=18.3), seen(low), 0.1)
    assert d.phase is Phase.FINAL and d.vel_ned_m_s[2] > 0
    wrong = np.array([4.0, -3.0, -18.0])  # a detector fooled this low would steer the vehicle away
    for i in range(20):
        d = m.step(view(0.5 + 0.1 * i, low, offboard=True, range_m=18.3), seen(wrong), 0.1)
    assert d.phase is Phase.FINAL
    assert d.vel_ned_m_s[0] < 0 and d.vel_ned_m_s[1] < 0  # still steering to the estimate made higher up


def test_pad_lost_low_and_aligned_starts_the_final_descent_on_the_estimate():
    m = mission(final_handover_height_m=0.0, lost_after_s=1.0)
    pos = np.array([0.5, 0.3, -15.0])  # below blind_final_max_height_m, nearly over the pad
    in_track(m, pos)
    t = 0.3
    while m.phase is Phase.TRACK and t < 5:
        d = m.step(view(t, pos, offboard=True), NOTHING, 0.1)
        t += 0.1
    assert d.phase is Phase.FINAL and "lost low" in d.reason
    for _ in range(30):
        d = m.step(view(t, pos, offboard=True, range_m=13.8), NOTHING, 0.1)
        t += 0.1
    assert d.vel_ned_m_s[2] == pytest.approx(ControlConfig().final_descent_speed_m_s)
    assert d.vel_ned_m_s[0] < 0 and d.vel_ned_m_s[1] < 0  # steering back over the pad estimate


def test_pad_lost_high_goes_back_to_acquire():
    m = mission(lost_after_s=1.0)
    pos = np.array([0.5, 0.3, -45.0])  # above blind_final_max_height_m
    in_track(m, pos)
    t = 0.3
    while m.phase is Phase.TRACK and t < 5:
        m.step(view(t, pos, offboard=True), NOTHING, 0.1)
        t += 0.1
    assert m.phase is Phase.ACQUIRE


def test_a_new_land_after_done_restarts_once_the_vehicle_is_aloft_again():
    m = mission()
    m.phase = Phase.LAND
    assert m.request_land() == "touching down"  # refused while touching down
    m.step(view(0.0, [0, 0, -1.2], on_ground=True, armed=False, in_air=False), NOTHING, 0.1)
    assert m.phase is Phase.DONE and not m.land_requested
    m.request_land()
    assert (
        m.step(view(1.0, [0, 0, -1.2], on_ground=True, armed=False, in_air=False), NOTHING, 0.1).phase
        is Phase.DONE
    )
    pos = np.array([2.0, 1.0, -20.0])  # the simulator was reset: hovering, armed
    d = m.step(view(2.0, pos), NOTHING, 0.1)  # on its first step aloft, as a companion waiting in HOLD
    assert d.phase is Phase.ACQUIRE and d.actions == (Action.START_OFFBOARD,)


def test_a_new_land_mid_landing_starts_over_as_a_fresh_companion_would():
    """One companion for many trials: 'land' during a landing restarts it with nothing carried over."""
    pos = np.array([3.0, -2.0, -40.0])
    used = mission(lost_after_s=1.0, acquire_hold_s=2.0)
    in_track(used, pos)
    for i in range(30):  # lose the pad: back to acquire, then searching (climbing)
        used.step(view(1.0 + 0.1 * i, pos, offboard=True), NOTHING, 0.1)
    assert used.phase is Phase.ACQUIRE
    fresh = mission(lost_after_s=1.0, acquire_hold_s=2.0)
    fresh.step(view(9.0, pos), NOTHING, 0.1)
    assert fresh.phase is Phase.HOLD
    assert used.request_land() is None and used.phase is Phase.HOLD
    assert fresh.request_land() is None
    start = np.array([-4.0, 5.0, -40.0])  # the simulator was reset elsewhere
    for i in range(40):
        t, p = 10.0 + 0.1 * i, start + np.array([0.05 * i, 0.0, 0.0])
        offboard = i > 0
        da = used.step(view(t, p, offboard=offboard), seen(p) if i % 7 else NOTHING, 0.1)
        db = fresh.step(view(t, p, offboard=offboard), seen(p) if i % 7 else NOTHING, 0.1)
        assert (da.phase, da.actions, da.reason) == (db.phase, db.actions, db.reason), i
        if db.vel_ned_m_s is None:
            assert da.vel_ned_m_s is None
        else:
            np.testing.assert_array_equal(da.vel_ned_m_s, db.vel_ned_m_s)
    assert fresh.phase is Phase.TRACK


@pytest.mark.parametrize("coast", [True, False])
def test_between_fixes_the_last_command_goes_on_or_the_vehicle_stops(coast):
    m = mission({"max_descent_speed_m_s": 2.0}, auto_land=True, coast_between_fixes=coast)
    pos = np.array([3.0, -2.0, -60.0])  # near the pad: aligned, moving over it and descending
    m.step(view(0.0, pos), NOTHING, 0.1)
    m.step(view(0.1, pos), NOTHING, 0.1)
    t = 0.2
    for _ in range(30):  # fixes every frame: the command builds up
        d = m.step(view(t, pos, offboard=True), seen(pos), 0.1)
        t += 0.1
    assert d.phase is Phase.TRACK and d.vel_ned_m_s[2] > 1.0 and np.linalg.norm(d.vel_ned_m_s[:2]) > 0.3
    v0 = d.vel_ned_m_s.copy()
    for _ in range(5):  # 0.5 s unseen (lost_after_s is 1 s)
        d = m.step(view(t, pos, offboard=True), seen(pos, coasting=1), 0.1)
        t += 0.1
    assert d.phase is Phase.TRACK and d.reason == "target unseen"
    if coast:
        np.testing.assert_allclose(d.vel_ned_m_s, v0, atol=1e-9)  # the last fix's command, unchanged
    else:
        assert d.vel_ned_m_s[2] < v0[2] - 0.2 and np.linalg.norm(d.vel_ned_m_s[:2]) < np.linalg.norm(v0[:2])
    while m.phase is Phase.TRACK:  # lost after lost_after_s: back to the acquisition, which stops
        d = m.step(view(t, pos, offboard=True), NOTHING, 0.1)
        t += 0.1
    assert d.phase is Phase.ACQUIRE and d.reason == "target lost"
