"""A SITL that cannot start: every trial is recorded as failed with the child's own reason, never dropped."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_sitl_that_cannot_start_fails_each_trial_with_its_reason(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "groundstation",
        "campaign",
        "--trials",
        "2",
        "--seed",
        "1",
        "--no-progress",
        "--model",
        str(ROOT / "models" / "helipad.pt"),
        "--out",
        str(tmp_path),
        "--workers",
        "1",
        "--set",
        'processes.extra_sitl_args=["--no-such-flag"]',
        "--set",
        "processes.start_retries=1",
        "--set",
        "probe.enabled=false",
    ]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 3, proc.stderr[-2000:]  # no trial could be flown: an infrastructure failure
    rep = json.loads((tmp_path / "report.json").read_text())
    assert rep["complete"] and rep["trials_done"] == 2 and rep["success_rate"] == 0.0
    assert rep["child_start_retries"] == 2  # one retry per trial, then the failure is recorded
    for r in rep["trials"]:
        assert r["outcome"] == "child_exited" and not r["success"]
        assert "pair start failed" in r["reason"] and "exited with code 2" in r["reason"], r["reason"]
        assert "--no-such-flag" in r["reason"] or "unrecognized" in r["reason"]
    for name in ("trajectories", "altitude"):  # plots are written even so, under --out, and so printed
        assert (tmp_path / f"{name}.png").is_file() and f"plot {name}: {tmp_path / name}.png" in proc.stdout
    log = (tmp_path / "logs" / "worker0_sitl.log").read_text()
    assert log.count("start:") == 4 and "unrecognized arguments" in log
