"""The exit-code table (docs/cli.md) for the outcomes a refusal cannot show: ``launch`` exits 1 when the
landing fails and 3 when a child fails, with the real SITL and companion (free ports, loopback)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "helipad.pt"


def _launch(out: Path, *sets: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "groundstation", "launch", "--start-ned", "8", "0", "-30", "--seed", "1",
           "--model", str(MODEL), "--out", str(out)]  # fmt: skip
    for kv in sets:
        cmd += ["--set", kv]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_launch_exits_1_when_the_landing_fails(tmp_path):
    """One second of sim time cannot land from 30 m: the landing ran and failed (timeout), status 1."""
    res = _launch(tmp_path, "trial.timeout_sim_s=1")
    assert res.returncode == 1, (res.stdout + res.stderr)[-3000:]
    rep = json.loads((tmp_path / "launch.json").read_text())
    assert rep["outcome"] == "timeout" and rep["success"] is False
    assert f"plot trajectories: {tmp_path / 'trajectories.png'}" in res.stdout  # the file that was written
    assert (tmp_path / "trajectories.png").is_file()


def test_launch_exits_3_when_a_child_cannot_start(tmp_path):
    """A SITL that exits at start-up is an infrastructure failure, not a failed landing: status 3."""
    res = _launch(tmp_path, 'processes.extra_sitl_args=["--no-such-flag"]', "processes.start_retries=0")
    assert res.returncode == 3, (res.stdout + res.stderr)[-3000:]
    assert "Traceback" not in res.stderr
