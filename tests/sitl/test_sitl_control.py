"""Sim control over Zenoh: reset puts the vehicle where asked (truth within 0.1 m), at any time and
repeatedly, armed and in Hold; pause/step/resume control sim time; bad requests get a clear refusal."""

import math
import time

import pytest

from msgs.sim import SimControlRequest, SimOp
from tests.sitl_harness import SimLink, SitlProcessHandle


@pytest.fixture(scope="module")
def sim():
    with SitlProcessHandle("--no-camera") as h:
        link = SimLink(h.ports.zenoh_endpoint)
        try:
            yield link
        finally:
            link.close()


def test_starts_disarmed_on_the_pad_and_publishes_truth_at_20_hz(sim):
    t = sim.latest()
    t_end = sim.wait_truth(lambda x: x.t_s >= t.t_s + 2.0, 10.0)
    n = sum(1 for x in sim.truths if t.t_s < x.t_s <= t_end.t_s)
    assert n >= 39, n  # 20 Hz in sim time
    assert not t.armed and t.landed and abs(t.pos_ned_m[0]) < 0.1 and abs(t.pos_ned_m[1]) < 0.1
    assert t.pad_ned_m == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "start", [(10.0, -20.0, -40.0), (-35.0, 5.0, -100.0), (0.0, 0.0, -20.0), (10.0, -20.0, -40.0)]
)
def test_reset_puts_the_vehicle_where_asked(sim, start):
    reply = sim.control(SimControlRequest(SimOp.RESET, start_ned_m=start, yaw_deg=30.0, seed=5))
    assert reply.ok, reply.error
    t0 = reply.data["t_s"]
    t = sim.wait_truth(lambda t: t.t_s >= t0, 5.0)
    assert math.dist(t.pos_ned_m, start) < 0.1, (t.pos_ned_m, start)
    assert t.armed and t.mode == "hold" and not t.landed
    later = sim.wait_truth(lambda t: t.t_s >= t0 + 1.0, 5.0)
    assert math.dist(later.pos_ned_m, start) < 0.5  # and it holds there


def test_pause_step_resume(sim):
    assert sim.control(SimControlRequest(SimOp.PAUSE)).ok
    t_paused = sim.latest().t_s
    time.sleep(0.5)
    assert sim.latest().t_s == pytest.approx(t_paused, abs=0.06)
    reply = sim.control(SimControlRequest(SimOp.STEP, duration_s=2.0))
    assert reply.ok and reply.data["t_s"] == pytest.approx(t_paused + 2.0, abs=0.06)
    assert sim.control(SimControlRequest(SimOp.RESUME)).ok
    assert sim.wait_truth(lambda t: t.t_s > t_paused + 2.5, 5.0)


def test_bad_requests_are_refused_with_a_reason(sim):
    r = sim.control(SimControlRequest(SimOp.RESET, start_ned_m=(0.0, 0.0, 5.0)))
    assert not r.ok and "start_ned_m" in r.error
    r = sim.control(SimControlRequest(SimOp.STEP, duration_s=1.0))
    assert not r.ok and "pause" in r.error
    r = sim.control(SimControlRequest(SimOp.CAMERA, enabled=True))
    assert not r.ok and "camera" in r.error
    for reply in sim.session.get(sim.keys.sim_control, payload=b'{"op": "warp"}', timeout=5.0):
        assert b'"ok":false' in reply.ok.payload.to_bytes() and b"warp" in reply.ok.payload.to_bytes()
