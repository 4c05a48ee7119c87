"""A campaign killed with SIGKILL resumes with ``--resume``: finished trials are kept, not flown again,
and every trial's result equals the uninterrupted run's; a resume with other settings is refused."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

from test_campaign_determinism import _strip
from test_campaign_e2e import ROOT, Campaign, _alive, _cmd


def _rows(report: dict) -> list[dict]:
    return _strip(report["trials"])


def test_sigkilled_campaign_resumes_to_the_uninterrupted_result(tmp_path):
    extra = ["probe.enabled=false"]
    ref = Campaign(_cmd(tmp_path / "ref", trials=2, workers=1, extra=extra))
    try:
        rc, out = ref.wait(timeout_s=300)
    finally:
        ref.cleanup()
    assert rc == 0, out[-3000:]
    want = json.loads((tmp_path / "ref" / "report.json").read_text())

    out_dir = tmp_path / "killed"
    report = out_dir / "report.json"
    c = Campaign(_cmd(out_dir, trials=2, workers=1, extra=extra))
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            c.descendants()  # remember the children, to check they die with it
            if report.is_file() and json.loads(report.read_text())["trials_done"] >= 1:
                break
            time.sleep(0.2)
        first = json.loads(report.read_text())
        assert first["trials_done"] == 1 and not first["complete"], first
        os.killpg(c.proc.pid, signal.SIGKILL)  # the ground station and everything in its session
        c.proc.wait(10)
        gone_by = time.monotonic() + 10
        while any(_alive(p) for p in c.pids_seen) and time.monotonic() < gone_by:
            time.sleep(0.1)
    finally:
        c.cleanup()
    done_index = first["trials"][0]["index"]
    done_csv = out_dir / first["trials"][0]["truth_csv"]
    mtime = done_csv.stat().st_mtime_ns

    r = Campaign([*_cmd(out_dir, trials=2, workers=1, extra=extra), "--resume"])
    try:
        rc, out = r.wait(timeout_s=300)
    finally:
        r.cleanup()
    assert rc == 0, out[-3000:]
    got = json.loads(report.read_text())
    assert got["complete"] and got["trials_done"] == 2
    assert done_csv.stat().st_mtime_ns == mtime, f"trial {done_index} was flown again"
    assert _rows(got) == _rows(want)  # every outcome, error and duration, to the bit

    # the same folder with settings that change results is refused before anything starts
    bad = subprocess.run(
        [*_cmd(out_dir, trials=2, workers=1, extra=[*extra, "trial.timeout_sim_s=21"]), "--resume"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2, bad.stderr
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and "--resume" in lines[0] and "other settings" in lines[0], bad.stderr
    assert json.loads(report.read_text()) == got  # nothing written
