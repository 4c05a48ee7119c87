"""Offboard position setpoints (SET_POSITION_TARGET_LOCAL_NED, position mask) on a real SITL process:
a 20 m step north from a 30 m hover is reached without overshooting and held, altitude kept."""

import time

from sitl.mavlink import client as mc
from sitl.mavlink.client import C
from tests.sitl_harness import SimLink, SitlProcessHandle

POSITION_ONLY = 0b0000_1101_1111_1000  # ignore velocity, acceleration and yaw rate; keep yaw


def test_position_setpoint_20_m_north_is_reached_without_overshoot():
    with SitlProcessHandle("--no-camera", "--start-ned", "0", "0", "-30") as h:
        link = SimLink(h.ports.zenoh_endpoint)
        conn = mc.connect(h.ports.offboard)
        try:
            n0 = link.wait_truth(lambda t: True, 10.0).pos_ned_m[0]

            def setpoint():
                conn.mav.set_position_target_local_ned_send(
                    0, conn.target_system, 1, C.MAV_FRAME_LOCAL_NED, POSITION_ONLY,
                    n0 + 20.0, 0.0, -30.0, 0, 0, 0, 0, 0, 0, 0.0, 0,
                )  # fmt: skip

            for _ in range(5):  # PX4 wants the stream before the switch
                setpoint()
                time.sleep(0.05)
            ack = mc.set_mode(conn, 6)
            assert ack is not None and ack.result == C.MAV_RESULT_ACCEPTED, ack
            t_start = link.truths[-1].t_s
            trace = []
            while link.truths[-1].t_s < t_start + 20.0:
                setpoint()
                time.sleep(0.05)
                t = link.truths[-1]
                trace.append((t.t_s - t_start, t.pos_ned_m[0] - n0, t.pos_ned_m[2], t.mode))
        finally:
            conn.close()
            link.close()
    north = [n for _, n, _, _ in trace]
    assert max(north) < 21.5, max(north)  # < 7.5% overshoot (two position loops in series gave 68%)
    settled = [n for t, n, _, _ in trace if t >= 12.0]
    assert settled and all(abs(n - 20.0) < 0.5 for n in settled), settled[:5]
    assert all(abs(d + 30.0) < 0.3 for _, _, d, _ in trace)
    assert {m for *_, m in trace} == {"offboard"}
