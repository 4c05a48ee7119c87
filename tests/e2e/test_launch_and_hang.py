"""``groundstation launch`` lands once with real processes and reports; a companion that hangs (SIGSTOP:
alive, silent) is detected as HUNG, its trial recorded with the reason, and the next trial runs."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time

from test_campaign_e2e import MODEL, ROOT, Campaign, _cmd, _cmdline, _wait_phase


def test_launch_lands_once_and_writes_its_report_and_plot(tmp_path):
    report = tmp_path / "launch.json"
    cmd = [
        sys.executable,
        "-m",
        "groundstation",
        "launch",
        "--clock",
        "lockstep",
        "--condition",
        "day",
        "--start-ned",
        "8",
        "0",
        "-30",
        "--seed",
        "1",
        "--model",
        str(MODEL),
        "--out",
        str(tmp_path),
        "--report",
        str(report),
        "--set",
        "trial.timeout_sim_s=120",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    rep = json.loads(report.read_text())
    for key in ("success", "final_error_xy_m", "final_error_z_m", "duration_s", "outcome"):
        assert key in rep, key
    # the companion's own e2e test lands from this start; here the launcher's plumbing must carry it
    assert rep["outcome"] == "landed" and rep["success"], rep
    assert rep["final_error_xy_m"] <= 4.0 and abs(rep["final_error_z_m"]) <= 1.0
    assert 10.0 < rep["duration_s"] < 120.0
    assert (tmp_path / rep["plots"]["trajectories"]).stat().st_size > 10_000
    assert len((tmp_path / "truth.csv").read_text().splitlines()) > 100
    assert "success" in proc.stdout  # the summary a person reads


def test_a_hung_companion_fails_its_trial_as_hung_and_the_pair_restarts(tmp_path):
    c = Campaign(
        _cmd(
            tmp_path,
            trials=2,
            workers=1,
            extra=["probe.enabled=false", "trial.hung_wall_s=8", "trial.infra_retries=0"],
        )
    )
    report = tmp_path / "report.json"
    stopped = None
    try:
        deadline = time.monotonic() + 150
        comp = sitl = None
        while (comp is None or sitl is None) and time.monotonic() < deadline:
            comp, sitl = c.find("companion"), c.find("sitl")
            time.sleep(0.1)
        assert comp and sitl, "the campaign never started its children"
        argv = _cmdline(sitl)
        phase = _wait_phase(int(argv[argv.index("--zenoh-port") + 1]), {"acquire", "track"}, timeout_s=120)
        assert phase in ("acquire", "track"), phase
        os.kill(comp, signal.SIGSTOP)  # alive but silent: no acks, so the lockstep SITL all but stops
        stopped = comp
        rc, out = c.wait(timeout_s=240)
    finally:
        if stopped is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(stopped, signal.SIGCONT)
        c.cleanup()
    assert rc == 0, out[-3000:]
    rep = json.loads(report.read_text())
    t0, t1 = rep["trials"]
    assert t0["outcome"] == "hung" and not t0["success"] and "sim time" in t0["reason"], t0
    assert t1["outcome"] in ("landed", "timeout") and t1["duration_s"] > 5.0, t1  # a fresh pair flew it
    assert rep["complete"] and rep["outcomes"]["hung"] == 1
