"""The companion against the real SITL, as processes on loopback (free ports, lockstep, day).

- lands from 8 m off and 30 m above the pad with --auto-land: truth within 4 m horizontally and
  1 m vertically (gear on the pad), disarmed;
- the companion is killed mid-descent: the SITL's offboard failsafe holds the vehicle (no fall,
  drift < 2 m over 10 s of sim time);
- the camera stream stops mid-descent: the companion holds (failsafe_hold, no descent), and resumes
  the landing when frames return (this one in realtime, as on the aircraft, and started by the
  ``companion/command`` queryable instead of --auto-land).
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
import zenoh

from msgs import (
    CompanionCommand,
    CompanionPhase,
    CompanionStatus,
    Keys,
    SimControlReply,
    SimControlRequest,
    SimOp,
    SimTruth,
)
from msgs.companion import CompanionOp
from msgs.zenoh_session import connect_peer

pytestmark = pytest.mark.e2e
log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[2]
MODEL = Path(os.environ.get("COMPANION_E2E_MODEL", ROOT / "models" / "helipad.pt"))
GEAR_HEIGHT_M = yaml.safe_load((ROOT / "configs" / "vehicle.yaml").read_text())["gear"]["height_m"]
START_NED = (8.0, 0.0, -30.0)
HIGH_START_NED = (
    8.0,
    0.0,
    -45.0,
)  # above mission.final_handover_height_m (30 m): the descent starts camera-guided
KEYS = Keys.for_instance(0)


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Proc:
    """A child process in its own session, logging to files, always stopped (TERM, then KILL)."""

    def __init__(self, name: str, cmd: list[str], logdir: Path):
        self.name, self.logdir = name, logdir
        self.out = open(logdir / f"{name}.out", "w")  # noqa: SIM115 (closed in stop)
        self.err = open(logdir / f"{name}.err", "w")  # noqa: SIM115
        env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
        self.p = subprocess.Popen(
            cmd, cwd=ROOT, stdout=self.out, stderr=self.err, env=env, start_new_session=True
        )

    def wait_for_line(self, text: str, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if text in (self.logdir / f"{self.name}.out").read_text():
                return
            if self.p.poll() is not None:
                break
            time.sleep(0.2)
        raise AssertionError(f"{self.name}: no {text!r} (rc={self.p.poll()}):\n{self.tail()}")

    def tail(self, n: int = 30) -> str:
        return "\n".join((self.logdir / f"{self.name}.err").read_text().splitlines()[-n:])

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.p.pid, sig)
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(self.p.pid, signal.SIGKILL)
                self.p.wait(timeout=10)
        self.out.close()
        self.err.close()


class Stack:
    """A lockstep SITL, an optional companion and a Zenoh observer (truth, status, sim control)."""

    def __init__(self, logdir: Path):
        self.logdir = logdir
        self.offboard_port = free_port(socket.SOCK_DGRAM)
        self.gcs_port = free_port(socket.SOCK_DGRAM)
        self.zenoh_port = free_port(socket.SOCK_STREAM)
        self.procs: dict[str, Proc] = {}
        self.truth: SimTruth | None = None
        self.status: CompanionStatus | None = None
        self.truth_log: list[SimTruth] = []
        self.status_log: list[CompanionStatus] = []
        self._lock = threading.Lock()
        self.session: zenoh.Session | None = None

    def start_sitl(self, clock: str, start_ned=START_NED) -> None:
        n, e, d = start_ned
        cmd = [sys.executable, "-m", "sitl", "--clock", clock, "--start-ned", str(n), str(e), str(d),
               "--condition", "day", "--seed", "1", "--offboard-port", str(self.offboard_port),
               "--gcs-port", str(self.gcs_port), "--zenoh-port", str(self.zenoh_port)]  # fmt: skip
        self.procs["sitl"] = sitl = Proc("sitl", cmd, self.logdir)
        sitl.wait_for_line("SITL READY", 180.0)
        self.session = connect_peer(f"tcp/127.0.0.1:{self.zenoh_port}")
        self.session.declare_subscriber(KEYS.sim_truth, self._on_truth)
        self.session.declare_subscriber(KEYS.companion_status, self._on_status)

    def start_companion(self, *extra: str) -> Proc:
        cmd = [sys.executable, "-m", "companion", "--mavlink", f"udpin://127.0.0.1:{self.offboard_port}",
               "--zenoh-connect", f"tcp/127.0.0.1:{self.zenoh_port}", "--model", str(MODEL),
               "--stats-json", str(self.logdir / "companion_stats.json"), *extra]  # fmt: skip
        self.procs["companion"] = proc = Proc("companion", cmd, self.logdir)
        return proc

    def _on_truth(self, sample: zenoh.Sample) -> None:
        t = SimTruth.decode(sample.payload.to_bytes())
        with self._lock:
            self.truth = t
            self.truth_log.append(t)

    def _on_status(self, sample: zenoh.Sample) -> None:
        s = CompanionStatus.decode(sample.payload.to_bytes())
        with self._lock:
            self.status = s
            self.status_log.append(s)

    def sim_control(self, req: SimControlRequest) -> SimControlReply:
        for reply in self.session.get(KEYS.sim_control, payload=req.encode(), timeout=10.0):
            if reply.ok is not None:
                return SimControlReply.decode(reply.ok.payload.to_bytes())
        raise AssertionError(f"no reply to {req}")

    def command(self, payload: bytes) -> SimControlReply:
        for reply in self.session.get(KEYS.companion_command, payload=payload, timeout=10.0):
            if reply.ok is not None:
                return SimControlReply.decode(reply.ok.payload.to_bytes())
        raise AssertionError(f"no reply to the command {payload!r}")

    def wait_until(self, what: str, cond, timeout_wall_s: float) -> None:
        deadline = time.monotonic() + timeout_wall_s
        while time.monotonic() < deadline:
            with self._lock:
                if self.truth is not None and cond(self.truth, self.status):
                    return
            for p in self.procs.values():
                if p.name == "sitl":
                    assert p.p.poll() is None, f"sitl died:\n{p.tail()}"
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what}; truth={self.truth}, status={self.status}\n"
                             + "\n".join(f"--- {p.name}\n{p.tail()}" for p in self.procs.values()))  # fmt: skip

    def close(self) -> None:
        for p in reversed(list(self.procs.values())):
            p.stop()
        if self.session is not None:
            self.session.close()


@pytest.fixture
def stack(tmp_path, request):
    s = Stack(tmp_path)
    try:
        clock, start = request.param if isinstance(request.param, tuple) else (request.param, START_NED)
        s.start_sitl(clock, start)
        yield s
    finally:
        s.close()


def height_of_gear(t: SimTruth) -> float:
    return (t.pad_ned_m[2] - t.pos_ned_m[2]) - GEAR_HEIGHT_M


def offset_xy(t: SimTruth) -> float:
    return math.hypot(t.pos_ned_m[0] - t.pad_ned_m[0], t.pos_ned_m[1] - t.pad_ned_m[1])


def in_phase(*phases: CompanionPhase):
    return lambda t, s: s is not None and s.phase in phases


@pytest.mark.parametrize("stack", ["lockstep"], indirect=True)
def test_lockstep_auto_landing_from_8m_off_30m_up(stack):
    stack.start_companion("--auto-land")
    stack.wait_until("touchdown and disarm", lambda t, s: t.landed and not t.armed, 420.0)
    t = stack.truth
    log.info(
        "landed %.2f m from the pad, gear %.2f m above it, at t=%.1f s",
        offset_xy(t),
        height_of_gear(t),
        t.t_s,
    )
    assert offset_xy(t) <= 4.0, t
    assert abs(height_of_gear(t)) <= 1.0, t
    phases = {s.phase for s in stack.status_log}
    assert {CompanionPhase.TRACK, CompanionPhase.FINAL, CompanionPhase.LAND} <= phases


def height(t: SimTruth) -> float:
    return t.pad_ned_m[2] - t.pos_ned_m[2]


def descending(t: SimTruth, s: CompanionStatus | None) -> bool:
    return s is not None and s.phase is CompanionPhase.TRACK and t.vel_ned_m_s[2] > 0.4


@pytest.mark.parametrize("stack", [("realtime", HIGH_START_NED)], indirect=True)
def test_camera_loss_holds_and_resumes_then_companion_loss_fails_safe(stack):
    """Realtime, as on the aircraft: the camera stops mid-descent, then the companion dies mid-descent
    (from high enough that the descent is still camera-guided, above the final handover height)."""
    companion = stack.start_companion()  # no --auto-land: the landing starts on the Zenoh command
    stack.wait_until("hold", in_phase(CompanionPhase.HOLD), 120.0)
    bad = stack.command(b'{"op": "loiter"}')
    assert not bad.ok and "loiter" in bad.error
    assert stack.command(CompanionCommand(CompanionOp.LAND).encode()).ok
    stack.wait_until("descent", descending, 180.0)

    assert stack.sim_control(SimControlRequest(SimOp.CAMERA, enabled=False)).ok
    stack.wait_until("failsafe hold", in_phase(CompanionPhase.FAILSAFE_HOLD), 10.0)
    time.sleep(2.0)  # the vehicle brakes (acceleration-limited), then holds
    h0, t0 = height(stack.truth), stack.truth.t_s
    stack.wait_until("3 s of hold", lambda t, s: t.t_s >= t0 + 3.0, 30.0)
    t = stack.truth
    log.info(
        "camera off: height change %.2f m over 3 s of hold, vz %.2f m/s", height(t) - h0, t.vel_ned_m_s[2]
    )
    assert stack.status.phase is CompanionPhase.FAILSAFE_HOLD and stack.status.reason == "camera stale"
    assert abs(height(t) - h0) < 0.5 and abs(t.vel_ned_m_s[2]) < 0.3, t

    assert stack.sim_control(SimControlRequest(SimOp.CAMERA, enabled=True)).ok
    stack.wait_until("landing resumed", lambda t, s: descending(t, s) and height(t) < h0 - 1.0, 60.0)

    companion.stop(signal.SIGKILL)  # mid-descent: no more setpoints, the autopilot's failsafe takes over
    time.sleep(0.1)
    t_kill, h_kill = stack.truth.t_s, height(stack.truth)
    stack.wait_until("failsafe engaged", lambda t, s: t.t_s >= t_kill + 2.5, 30.0)
    p0 = np.array(stack.truth.pos_ned_m)
    stack.wait_until("10 s of failsafe hold", lambda t, s: t.t_s >= t_kill + 12.5, 60.0)
    t = stack.truth
    drift = float(np.linalg.norm(np.array(t.pos_ned_m) - p0))
    log.info(
        "companion killed at h=%.1f m: mode %s, drift %.2f m over 10 s, height %.1f m",
        h_kill,
        t.mode,
        drift,
        height(t),
    )
    assert t.mode != "offboard" and not t.landed and t.armed, t
    assert drift < 2.0, (drift, t)
    assert height(t) > h_kill - 4.0, (h_kill, t)  # no fall: only the braking after the 1 s loss timeout
