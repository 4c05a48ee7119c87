"""Hardware in the loop with our own SITL standing in for the external autopilot.

The SITL runs with its camera off (``--no-camera``), starting disarmed on the pad; the ground station
(``python -m groundstation launch --external-autopilot``, a real process) owns the SITL's GCS link,
forwards it to the camera server (``python -m sitl.camera serve``) that renders from the MAVLink pose,
starts the unchanged companion, waits until the autopilot is ready, takes off, flies to the start and
commands the landing. Judged on the SITL's own truth (not on the telemetry the ground station scored):
landed and disarmed within 4 m horizontally and 1 m vertically (gear on the pad) of the pad centre.

The second test turns on the PX4 behaviours a real PX4 SIH showed (sitl/autopilot/health.py): ARM
temporarily rejected right after an auto-disarm and while the mission computer link is lost, and an
altitude estimate that drifts; the station must wait, retry, score against the ground it took off
from, and keep every trial when a refusal (injected over the parameter protocol) or SIGTERM ends a run.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from sitl.autopilot import ARM_DENIED_HEALTH, MISSION_COMPUTER_REGAINED
from sitl.mavlink import client as mc
from tests.sitl_harness import SimLink, SitlPorts, SitlProcessHandle

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
GEAR_HEIGHT_M = yaml.safe_load((ROOT / "configs" / "vehicle.yaml").read_text())["gear"]["height_m"]
START_NED = (10.0, 0.0, -30.0)


def _free(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _launch(ports: SitlPorts, out: Path, *args: str) -> tuple[subprocess.Popen, Path]:
    """The ground station as a real process on the SITL's links; (process, its report path)."""
    report = out / "external.json"
    cmd = [sys.executable, "-m", "groundstation", "launch", "--external-autopilot", "--mavlink", f"udpin:127.0.0.1:{ports.gcs}",
           "--companion-mavlink", f"udpin://127.0.0.1:{ports.offboard}",
           "--pose-port", str(_free(socket.SOCK_DGRAM)), "--zenoh-port", str(_free(socket.SOCK_STREAM)),
           "--rest-height-m", str(GEAR_HEIGHT_M), "--out", str(out), "--report", str(report), "-v", *args]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    out.mkdir(parents=True, exist_ok=True)
    with (out / "external.log").open("w") as log:
        gs = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
    return gs, report


def _wait(gs: subprocess.Popen, timeout_s: float) -> int:
    try:
        return gs.wait(timeout=timeout_s)
    finally:
        if gs.poll() is None:
            os.killpg(gs.pid, signal.SIGKILL)
            gs.wait(timeout=10)


def _tail(out: Path) -> str:
    return (out / "external.log").read_text()[-3000:]


def _on_pad(end) -> tuple[float, float]:
    xy = math.hypot(end.pos_ned_m[0] - end.pad_ned_m[0], end.pos_ned_m[1] - end.pad_ned_m[1])
    return xy, (end.pad_ned_m[2] - end.pos_ned_m[2]) - GEAR_HEIGHT_M


def test_lands_an_external_autopilot(tmp_path):
    ports = SitlPorts()
    with SitlProcessHandle("--no-camera", "--seed", "1", ports=ports) as sitl:
        truth = SimLink(ports.zenoh_endpoint)
        try:
            gs, report = _launch(ports, tmp_path, "--start-ned", *map(str, START_NED))
            rc = _wait(gs, 420)
        finally:
            with truth._lock:
                history = list(truth.truths)
            truth.close()
        assert report.exists(), f"no report (rc={rc}):\n{_tail(tmp_path)}\n{sitl.log_tail()}"
        rep = json.loads(report.read_text())
        assert rc == 0 and rep["successes"] == 1 and rep["complete"], (rep, _tail(tmp_path))
    assert rep["schema"] == "vtol-campaign-report/1" and rep["ci95"][1] == 1.0
    assert (tmp_path / rep["plots"]["trajectories"]).is_file() and (
        tmp_path / rep["trials"][0]["truth_csv"]
    ).is_file()
    # the vehicle really went to the start point (the landing began 10 m off and 30 m up) ...
    assert any(math.dist(t.pos_ned_m, START_NED) < 1.5 for t in history), "never at the start point"
    # ... and the SITL's own truth agrees: on the pad, on its gear, disarmed
    end = history[-1]
    xy, z = _on_pad(end)
    assert end.landed and not end.armed, end
    assert xy <= 4.0 and abs(z) <= 1.0, (xy, z, rep)


PX4_LIKE = ("--set", "SIM_DISARM_HLTH=6", "--set", "COM_OBC_LOSS_T=2", "--set", "SIM_Z_DRIFT=-0.012")
NEAR_START = ("--start-ned", "6", "0", "-20")


def test_px4_refusals_are_waited_out_retried_and_never_lose_a_trial(tmp_path):
    ports = SitlPorts()
    with SitlProcessHandle("--no-camera", "--seed", "2", *PX4_LIKE, ports=ports) as sitl:
        truth = SimLink(ports.zenoh_endpoint)
        try:
            # run A: the second ARM comes right after the first landing's auto-disarm and is refused
            gs, report = _launch(ports, tmp_path / "a", *NEAR_START, "--trials", "2")
            rc = _wait(gs, 600)
            with truth._lock:
                end_a = truth.truths[-1]
            assert report.exists(), f"no report (rc={rc}):\n{_tail(tmp_path / 'a')}\n{sitl.log_tail()}"
            a = json.loads(report.read_text())
            assert rc == 0 and a["successes"] == 2, (a, _tail(tmp_path / "a"))
            # inject a lasting refusal over the parameter protocol (between runs the GCS port is free)
            gcs = mc.connect(ports.gcs)
            gcs.mav.param_set_send(gcs.target_system, 1, b"SIM_DISARM_HLTH", 120.0, 9)
            assert mc.recv(
                gcs, "PARAM_VALUE", cond=lambda m: m.param_id == "SIM_DISARM_HLTH" and m.param_value == 120
            )
            gcs.close()
            # run B: a fresh companion (the first one's link was lost), then a refusal, then SIGTERM
            gs, report_b = _launch(
                ports, tmp_path / "b", *NEAR_START, "--trials", "3", "--ready-timeout-s", "8"
            )
            deadline = time.monotonic() + 480
            while time.monotonic() < deadline and gs.poll() is None:
                done = json.loads(report_b.read_text())["trials_done"] if report_b.exists() else 0
                if done >= 2:
                    break
                time.sleep(1.0)
            time.sleep(3.0)  # into trial 2's wait for readiness
            gs.send_signal(signal.SIGTERM)
            rc_b = _wait(gs, 60)
        finally:
            truth.close()
    b = json.loads(report_b.read_text())
    tail_b = _tail(tmp_path / "b")
    # A: the retried ARM, in the autopilot's words; both landings scored from the ground they took off from
    t0, t1 = a["trials"]
    assert ARM_DENIED_HEALTH in t1["statustexts"], t1
    assert t1["ground_local_z_m"] < t0["ground_local_z_m"] - 0.3  # the estimate drifted over trial 0
    assert all(abs(t["final_error_z_m"]) <= 1.0 and t["final_error_xy_m"] <= 4.0 for t in (t0, t1))
    # the height is the barometer's (no drift, as PX4's): the estimate alone would be off by the drift
    assert all(
        t["final_error_z_source"] == "barometer" and abs(t["final_error_z_m"]) < 0.25 for t in (t0, t1)
    )
    assert t1["final_error_z_estimate_m"] > t1["final_error_z_m"] + 0.2, t1
    xy, z = _on_pad(end_a)  # the SITL's truth: really on the pad
    assert end_a.landed and not end_a.armed and xy <= 4.0 and abs(z) <= 1.0, (end_a, a)
    # B: waited for the new companion's link; then trial 1 refused with PX4's reason; SIGTERM kept both
    assert "Connection to mission computer lost" in sitl.log_path.read_text()
    assert rc_b == 130 and not b["complete"] and b["external"]["stop_reason"] == "interrupted", (b, tail_b)
    assert b["trials_done"] == 2 and b["unfinished_trials"] == [2], b
    r0, r1 = b["trials"]
    assert MISSION_COMPUTER_REGAINED in r0["statustexts"] and r0["success"], r0
    assert r1["outcome"] == "refused" and not r1["success"] and ARM_DENIED_HEALTH in r1["reason"], r1
