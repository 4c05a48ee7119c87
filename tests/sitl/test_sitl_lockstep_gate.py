"""The lockstep gate on its own, with the acks and setpoints a companion and MAVSDK would produce from
other threads: fresh setpoints are latched, re-sends change nothing, stale ones are never taken for fresh,
and a missing ack ends in a bounded, counted wait."""

import math
import threading
import time

from msgs.lockstep import FrameAck
from sitl.app.lockstep import LockstepGate
from sitl.autopilot import OffboardSetpoint, SetpointKind


def vel(vn, ve=0.0, vd=0.0, yaw_deg=0.0):
    return OffboardSetpoint(SetpointKind.VEL_NED, (vn, ve, vd), yaw_rad=math.radians(yaw_deg))


def ack(seq, vn, yaw_deg=0.0):
    return FrameAck(seq, seq * 100_000, setpoint_seq=seq, vel_ned_m_s=(vn, 0.0, 0.0), yaw_deg=yaw_deg)


def later(delay_s, fn, *args):
    t = threading.Timer(delay_s, fn, args)
    t.start()
    return t


def test_waits_for_the_setpoint_the_ack_echoes():
    gate = LockstepGate()
    gate.push_setpoint(vel(1.0))  # left over from frame 0
    gate.push_ack(ack(1, 2.0))  # frame 1 decided 2.0 m/s, but its setpoint is still in flight
    t = later(0.2, gate.push_setpoint, vel(2.0))
    t0 = time.monotonic()
    r = gate.wait(1, timeout_s=5.0)
    t.join()
    assert r.matched and r.setpoint.vec == (2.0, 0.0, 0.0)
    assert 0.15 < time.monotonic() - t0 < 2.0


def test_resends_do_not_change_the_latched_value():
    gate = LockstepGate()
    for _ in range(5):  # MAVSDK re-sending the same setpoint on its wall clock
        gate.push_setpoint(vel(0.5, yaw_deg=90.0))
    gate.push_ack(ack(4, 0.5, yaw_deg=90.0))
    r = gate.wait(4, timeout_s=1.0)
    assert r.matched and r.setpoint.vec == (0.5, 0.0, 0.0) and gate.acked_frames == 1


def test_ack_without_setpoint_latches_nothing():
    gate = LockstepGate()
    gate.push_setpoint(vel(3.0))
    gate.push_ack(FrameAck(2, 200_000))
    r = gate.wait(2, timeout_s=1.0)
    assert r.matched and r.setpoint is None


def test_missing_ack_is_a_bounded_counted_drop():
    gate = LockstepGate()
    gate.push_ack(ack(1, 1.0))  # an ack for another frame does not release frame 2
    t0 = time.monotonic()
    r = gate.wait(2, timeout_s=0.3)
    assert not r.matched and r.ack is None
    assert 0.29 <= time.monotonic() - t0 < 1.0 and gate.dropped_frames == 1


def test_body_frame_echo_must_match_a_body_setpoint():
    gate = LockstepGate()
    gate.push_setpoint(vel(1.0))  # NED, same numbers
    gate.push_ack(
        FrameAck(3, 300_000, setpoint_seq=3, vel_ned_m_s=(1.0, 0.0, 0.0), yawspeed_deg_s=0.0, body_frame=True)
    )
    assert not gate.wait(3, timeout_s=0.2).matched
    gate.push_setpoint(OffboardSetpoint(SetpointKind.VEL_BODY, (1.0, 0.0, 0.0), yaw_rate_rad_s=0.0))
    gate.push_ack(
        FrameAck(4, 400_000, setpoint_seq=4, vel_ned_m_s=(1.0, 0.0, 0.0), yawspeed_deg_s=0.0, body_frame=True)
    )
    assert gate.wait(4, timeout_s=1.0).matched


def test_interrupt_ends_a_wait_without_counting_a_drop():
    gate = LockstepGate()
    t = later(0.2, gate.interrupt)
    t0 = time.monotonic()
    r = gate.wait(1, timeout_s=20.0)
    t.join()
    assert time.monotonic() - t0 < 1.0 and not r.matched and gate.dropped_frames == 0


def test_a_control_request_releases_a_held_frame_at_once():
    queued: list[str] = []
    gate = LockstepGate(lambda: bool(queued))  # a companion that is gone: no ack will come for frame 5

    def request():
        queued.append("pause")
        gate.control_arrived()

    t = later(0.2, request)
    t0 = time.monotonic()
    r = gate.wait(5, timeout_s=20.0)
    t.join()
    assert time.monotonic() - t0 < 1.0 and r.released and r.setpoint is None
    assert gate.dropped_frames == 0 and gate.released_for_control == 1
    queued.clear()  # the sim loop served it; a late notification releases nothing
    gate.control_arrived()
    assert not gate.wait(6, timeout_s=0.2).released and gate.dropped_frames == 1
