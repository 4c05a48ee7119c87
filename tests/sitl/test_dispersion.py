"""``python -m sitl.vehicle dispersion``: batched descents in turbulence, run as the CLI a user runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sitl.vehicle", "dispersion", "--no-progress", *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_dispersion_reports_touchdowns_that_spread_with_turbulence(tmp_path):
    report = tmp_path / "report.json"
    out = _cli("--vehicles", "8", "--sigma", "0,1.5", "--start-height-m", "3", "--seed", "4",
               "--out", str(tmp_path), "--report", str(report), cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert "touchdown dispersion" in out.stdout
    rep = json.loads(report.read_text())
    calm, gusty = rep["cases"]
    assert calm["touched_down"] == gusty["touched_down"] == 8
    assert calm["radial_error_m"]["max"] < 0.02  # no wind: straight down onto the target
    assert abs(calm["sink_rate_at_touchdown_m_s"]["mean"] - 1.0) < 0.1  # the commanded 1 m/s
    assert calm["bounce_m"]["max"] < 0.2  # comes to rest on the gear
    assert gusty["radial_error_m"]["max"] > calm["radial_error_m"]["max"]  # gusts push them apart
    assert gusty["within_1_m"] == 1.0
    assert (tmp_path / "touchdown.png").stat().st_size > 10_000
    again = tmp_path / "again.json"
    assert _cli("--vehicles", "8", "--sigma", "1.5", "--start-height-m", "3", "--seed", "4", "--out", str(tmp_path),
                "--report", str(again), cwd=tmp_path).returncode == 0  # fmt: skip
    assert json.loads(again.read_text())["cases"][0]["radial_error_m"] == gusty["radial_error_m"]  # seeded


def test_dispersion_refuses_bad_arguments_naming_them(tmp_path):
    bad_sigma = _cli("--vehicles", "2", "--sigma", "-1", "--out", str(tmp_path), cwd=tmp_path)
    assert bad_sigma.returncode == 2 and "--sigma: got -1.0" in bad_sigma.stderr
    bad_descent = _cli("--descent-m-s", "9", "--out", str(tmp_path), cwd=tmp_path)
    assert bad_descent.returncode == 2 and "--descent-m-s" in bad_descent.stderr
    bad_list = _cli("--sigma", "a,b", "--out", str(tmp_path), cwd=tmp_path)
    assert bad_list.returncode == 2 and "--sigma" in bad_list.stderr
