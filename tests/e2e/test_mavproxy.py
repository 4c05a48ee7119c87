"""A pilot's ground station flies the SITL: a real MAVProxy process on the SITL's GCS port, driven line
by line through its stdin as a pilot types, checked against the SITL's truth (Zenoh ``sim/truth``):
parameters listed, shown and set (the new take-off height is the height flown), arm, take-off, land,
auto-disarm. MAVProxy's own printout is checked only for what a pilot reads: PX4 mode names and arming.

MAVProxy 1.8.75's ``mode NAME`` cannot command any PX4 (it hands pymavlink's PX4 mode tuple to
``set_mode``: "required argument is not a float"); the pilot's way, used here, is
``long DO_SET_MODE 1 <main> <sub>`` (docs/aircraft.md).
"""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sitl.autopilot import PARAMS
from tests.sitl_harness import SimLink, SitlProcessHandle

pytestmark = pytest.mark.e2e

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"
TAKEOFF_ALT_M = 6.0
GEAR_HEIGHT_M = 1.2  # the SITL's gear: local z at rest on the pad


class MavProxy:
    """``mavproxy.py`` as a child process: lines in through stdin, its console lines collected."""

    def __init__(self, gcs_port: int, cwd: Path) -> None:
        if not MAVPROXY.exists():
            pytest.fail(f"{MAVPROXY} missing: mavproxy is a pinned dev dependency (make setup)")
        self.proc = subprocess.Popen(
            [str(MAVPROXY), f"--master=udpin:127.0.0.1:{gcs_port}", "--no-state"],
            cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
        )  # fmt: skip
        self.lines: list[str] = []
        self._since = 0  # wait_for reads what came after the last line sent
        self._lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip())

    def send(self, line: str) -> None:
        with self._lock:
            self._since = len(self.lines)
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def wait_for(self, pattern: str, timeout_s: float) -> re.Match:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                for line in self.lines[self._since :]:
                    if m := re.search(pattern, line):
                        return m
            time.sleep(0.05)
        raise AssertionError(
            f"MAVProxy never printed {pattern!r}; last lines:\n" + "\n".join(self.lines[-30:])
        )

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)


def test_mavproxy_sets_a_param_arms_takes_off_and_lands(tmp_path):
    with SitlProcessHandle("--no-camera") as sitl:
        sim = SimLink(sitl.ports.zenoh_endpoint)
        mp = MavProxy(sitl.ports.gcs, tmp_path)
        try:
            start = sim.latest()
            assert not start.armed and start.landed
            mp.wait_for(r"Detected vehicle 1:1", 30)
            mp.wait_for(rf"Received {len(PARAMS)} parameters", 60)  # after its MAVLink-FTP try times out
            mp.send("param show MPC_XY_VEL_MAX")
            default = next(p.default for p in PARAMS if p.name == "MPC_XY_VEL_MAX")
            shown = float(mp.wait_for(r"MPC_XY_VEL_MAX\s+(-?[\d.]+)", 10).group(1))
            assert shown == pytest.approx(default, rel=1e-6)
            mp.send(f"param set MIS_TAKEOFF_ALT {TAKEOFF_ALT_M}")
            time.sleep(1.0)
            mp.send("arm throttle")
            sim.wait_truth(lambda t: t.armed, 10)
            mp.wait_for(r"\bARMED\b", 5)
            mp.send(f"takeoff {TAKEOFF_ALT_M}")
            sim.wait_truth(lambda t: t.mode == "takeoff", 10)
            mp.wait_for(r"TAKEOFF>", 10)
            mp.wait_for(r"LOITER>", 40)
            sim.wait_truth(lambda t: t.mode == "hold" and not t.landed, 40)  # take-off done: Hold, as PX4
            time.sleep(2.0)
            hold = sim.latest()
            assert -hold.pos_ned_m[2] == pytest.approx(TAKEOFF_ALT_M, abs=0.5), (
                "MIS_TAKEOFF_ALT, set over MAVProxy"
            )
            mp.send("long DO_SET_MODE 1 4 6")  # AUTO.LAND
            sim.wait_truth(lambda t: t.mode == "land", 10)
            mp.wait_for(r"LAND>", 10)
            down = sim.wait_truth(lambda t: t.landed and not t.armed, 60)  # land detector, auto-disarm
            assert abs(down.pos_ned_m[2] + GEAR_HEIGHT_M) < 0.3
            assert max(abs(down.pos_ned_m[0]), abs(down.pos_ned_m[1])) < 1.0  # straight down, on the pad
            mp.wait_for(r"\bDISARMED\b", 10)
            assert not any("fence breach" in line for line in mp.lines)
        finally:
            mp.close()
            sim.close()
