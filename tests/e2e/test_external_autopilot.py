"""Hardware in the loop with our own SITL standing in for the external autopilot.

The SITL runs with its camera off (``--no-camera``), starting disarmed on the pad; the ground station
(``python -m groundstation launch --external-autopilot``, a real process) owns the SITL's GCS link,
forwards it to the camera server (``python -m sitl.camera serve``) that renders from the MAVLink pose,
starts the unchanged companion, takes off, flies to 10 m off and 30 m up, and commands the landing. Judged on the
SITL's own truth (not on the telemetry the ground station scored): landed and disarmed within 4 m
horizontally and 1 m vertically (gear on the pad) of the pad centre.
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from sitl.app.harness import SimLink, SitlPorts, SitlProcessHandle

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
GEAR_HEIGHT_M = yaml.safe_load((ROOT / "configs" / "vehicle.yaml").read_text())["gear"]["height_m"]
START_NED = (10.0, 0.0, -30.0)


def _free(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_lands_an_external_autopilot(tmp_path):
    ports = SitlPorts()
    with SitlProcessHandle("--no-camera", "--seed", "1", ports=ports) as sitl:
        truth = SimLink(ports.zenoh_endpoint)
        report = tmp_path / "external.json"
        cmd = [sys.executable, "-m", "groundstation", "launch", "--external-autopilot", "--mavlink", f"udpin:127.0.0.1:{ports.gcs}",
               "--companion-mavlink", f"udpin://127.0.0.1:{ports.offboard}",
               "--pose-port", str(_free(socket.SOCK_DGRAM)), "--zenoh-port", str(_free(socket.SOCK_STREAM)),
               "--start-ned", *map(str, START_NED), "--rest-height-m", str(GEAR_HEIGHT_M),
               "--out", str(tmp_path), "--report", str(report), "-v"]  # fmt: skip
        env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
        log = (tmp_path / "external.log").open("w")
        gs = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
        try:
            rc = gs.wait(timeout=420)
        finally:
            if gs.poll() is None:
                os.killpg(gs.pid, 9)
                gs.wait(timeout=10)
            log.close()
            with truth._lock:
                history = list(truth.truths)
            truth.close()
        tail = (tmp_path / "external.log").read_text()[-3000:]
        assert report.exists(), f"no report (rc={rc}):\n{tail}\n{sitl.log_tail()}"
        rep = json.loads(report.read_text())
        assert rc == 0 and rep["success"], (rep, tail)
    # the vehicle really went to the start point (the landing began 10 m off and 30 m up) ...
    assert any(math.dist(t.pos_ned_m, START_NED) < 1.5 for t in history), "never at the start point"
    # ... and the SITL's own truth agrees: on the pad, on its gear, disarmed
    end = history[-1]
    xy = math.hypot(end.pos_ned_m[0] - end.pad_ned_m[0], end.pos_ned_m[1] - end.pad_ned_m[1])
    z = (end.pad_ned_m[2] - end.pos_ned_m[2]) - GEAR_HEIGHT_M
    assert end.landed and not end.armed, end
    assert xy <= 4.0 and abs(z) <= 1.0, (xy, z, rep)
