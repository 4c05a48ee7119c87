"""Opt-in: land a real PX4 SITL (SIH, no Gazebo) with the unchanged companion, several times in a row.

    VTOL_PX4_BIN=/path/to/PX4-Autopilot/build/px4_sitl_default/bin/px4 pytest -m px4 tests/e2e/test_px4_sih.py

This project never builds or ships PX4: build it yourself (docs/px4.md: ``make px4_sitl_default`` in a
PX4-Autopilot checkout) and point ``VTOL_PX4_BIN`` at the binary. Without it the test skips and says so.
It starts PX4 as ``PX4_SIM_MODEL=sihsim_quadx PX4_SIMULATOR=sihsim px4 -i N -w <tmp> -d <bin>/../etc``
(``VTOL_PX4_ETC`` overrides that etc/, e.g. for a build whose startup scripts call a module it left
out; a fresh working directory, so fresh parameters; instance N = ``VTOL_PX4_INSTANCE``, default 5: the
companion's port is 14540+N, while PX4 sends its ground-station stream to 14550 whatever N, so close
QGroundControl), waits for "Ready for takeoff", and flies ``VTOL_PX4_TRIALS`` landings (default 3) from
(9, -7, -25) m with ``python -m groundstation launch --external-autopilot``. Every trial must land within
4 m / 1 m as the station scores it (PX4's own estimate, against the ground it took off from: no ground
truth exists here); the report and plots must be written. PX4's MAVLink goes to 127.0.0.1 only.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PX4_BIN = os.environ.get("VTOL_PX4_BIN")
INSTANCE = int(os.environ.get("VTOL_PX4_INSTANCE", "5"))
TRIALS = int(os.environ.get("VTOL_PX4_TRIALS", "3"))
ETC = os.environ.get("VTOL_PX4_ETC")  # PX4's etc/ (startup scripts); default <bin>/../etc

pytestmark = [
    pytest.mark.px4,
    pytest.mark.e2e,
    pytest.mark.skipif(
        not PX4_BIN,
        reason="VTOL_PX4_BIN is not set: build PX4 SITL yourself (docs/px4.md) and run "
        "VTOL_PX4_BIN=/path/to/build/px4_sitl_default/bin/px4 pytest -m px4",
    ),
]


@pytest.fixture
def px4(tmp_path):
    binary = Path(PX4_BIN or "")
    if not binary.is_file() or not os.access(binary, os.X_OK):
        pytest.fail(f"VTOL_PX4_BIN={PX4_BIN} is not an executable file")
    env = {**os.environ, "PX4_SIM_MODEL": "sihsim_quadx", "PX4_SIMULATOR": "sihsim"}
    log_path = tmp_path / "px4.log"
    with log_path.open("w") as log:
        proc = subprocess.Popen(
            [str(binary), "-i", str(INSTANCE), "-w", str(tmp_path / "rootfs"), "-d", ETC or str(binary.parent.parent / "etc")],
            env=env,
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 90
        while "Ready for takeoff" not in log_path.read_text(errors="replace"):
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(
                    f"PX4 not ready (rc={proc.poll()}):\n{log_path.read_text(errors='replace')[-3000:]}"
                )
            time.sleep(0.5)
        yield log_path
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)


def test_px4_sih_lands_again_and_again(px4, tmp_path):
    out = tmp_path / "gs"
    report = out / "external.json"
    cmd = [sys.executable, "-m", "groundstation", "launch", "--external-autopilot",
           "--mavlink", "udpin:127.0.0.1:14550", "--companion-mavlink", f"udpin://127.0.0.1:{14540 + INSTANCE}",
           "--instance", str(INSTANCE), "--rest-height-m", "0", "--start-ned", "9", "-7", "-25", "--condition", "day",
           "--trials", str(TRIALS), "--out", str(out), "--report", str(report), "-v"]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    out.mkdir(parents=True)
    with (out / "external.log").open("w") as log:
        gs = subprocess.Popen(
            cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        rc = gs.wait(timeout=240 * TRIALS + 180)
    finally:
        if gs.poll() is None:
            os.killpg(gs.pid, signal.SIGKILL)
            gs.wait(timeout=10)
    tail = (
        (out / "external.log").read_text()[-4000:]
        + "\n--- px4 ---\n"
        + px4.read_text(errors="replace")[-2000:]
    )
    assert report.exists(), f"no report (rc={rc}):\n{tail}"
    rep = json.loads(report.read_text())
    rows = [(t["outcome"], t["final_error_xy_m"], t["final_error_z_m"], t["reason"]) for t in rep["trials"]]
    assert rc == 0 and rep["successes"] == TRIALS and rep["complete"], (rows, tail)
    assert all(t["final_error_xy_m"] <= 4.0 and abs(t["final_error_z_m"]) <= 1.0 for t in rep["trials"]), rows
    assert (out / rep["plots"]["trajectories"]).is_file() and (out / rep["plots"]["altitude"]).is_file()
