"""The ground station's MAVLink client (groundstation/external/gcs.py) against a real SITL process with
PX4's mission-computer behaviour on (COM_OBC_LOSS_T): a pymavlink "companion" on the offboard link sends
onboard-controller heartbeats, stops, and comes back. The station must read readiness from SYS_STATUS
and PX4's STATUSTEXT, get PX4's whole 51-character refusal (two STATUSTEXT chunks joined), and arm once
the link is back."""

import threading
import time

import pytest

from groundstation.external.gcs import CommandRefused, GcsLink
from sitl.autopilot import ARM_DENIED_HEALTH, MISSION_COMPUTER_LOST, MISSION_COMPUTER_REGAINED
from sitl.mavlink import client as mc
from sitl.mavlink.client import C
from tests.sitl_harness import SitlProcessHandle

pytestmark = pytest.mark.e2e


class Companion:
    """Onboard-controller heartbeats at 2 Hz on the offboard link while ``on`` is set."""

    def __init__(self, port: int) -> None:
        self.conn = mc.connect(port)
        self.on, self._stop = threading.Event(), threading.Event()
        self.on.set()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self) -> None:
        while not self._stop.wait(0.5):
            if self.on.is_set():
                self.conn.mav.heartbeat_send(C.MAV_TYPE_ONBOARD_CONTROLLER, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def close(self) -> None:
        self._stop.set()
        self._t.join(timeout=2)
        self.conn.close()


def _until(pred, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if v := pred():
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_readiness_refusal_and_statustext_follow_the_mission_computer_link():
    with SitlProcessHandle("--no-camera", "--set", "COM_OBC_LOSS_T=1") as sitl:
        companion = Companion(sitl.ports.offboard)
        link = GcsLink(f"udpin:127.0.0.1:{sitl.ports.gcs}", None)
        try:
            _until(lambda: link.state() is not None and not link.readiness_problems(), 10, "ready")
            companion.on.clear()  # the companion goes away
            _until(lambda: MISSION_COMPUTER_LOST in link.texts_since(0), 6, "the loss STATUSTEXT")
            prearm = "pre-arm checks failing (SYS_STATUS)"
            problems = _until(lambda: (p := link.readiness_problems()) and prearm in p and p, 3, "SYS_STATUS")
            assert f"autopilot: {MISSION_COMPUTER_LOST}" in problems
            with pytest.raises(CommandRefused) as refused:
                link.arm()
            assert refused.value.temporary and ARM_DENIED_HEALTH in refused.value.texts  # joined whole
            assert ARM_DENIED_HEALTH in str(refused.value)
            companion.on.set()  # and comes back
            _until(lambda: MISSION_COMPUTER_REGAINED in link.texts_since(0), 6, "the regained STATUSTEXT")
            _until(lambda: not link.readiness_problems(), 3, "ready again")
            link.arm()
            _until(lambda: link.state().armed, 3, "armed")
            link.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        finally:
            link.close()
            companion.close()
