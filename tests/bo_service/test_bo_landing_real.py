"""One real landing evaluation: the real ``groundstation train`` fine-tunes models/helipad.pt for one
epoch on a tiny synthetic dataset, the real ``campaign`` flies one short trial (SITL + companion as
processes), and the study journals it; a rerun starts no process and changes nothing.

Kept small on purpose (one epoch on 8 tiles, one trial from 8-10 m with a 10 s sim timeout): it checks
the plumbing between the BO service and interface 6, not the detector or the landing quality.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bo_service.journal import StudyStore
from bo_service.landing import landing_job
from bo_service.runner import run_study
from tests.bo_service.cli_helpers import REPO, cli_env, journal_records

TINY_CAMPAIGN = [
    "--no-progress", "--set", "start.half_range_xy_m=3.0", "--set", "start.height_min_m=8.0",
    "--set", "start.height_max_m=10.0", "--set", "trial.timeout_sim_s=10", "--set", "trial.hung_wall_s=60",
    "--set", "probe.enabled=false",
]  # fmt: skip


@pytest.mark.e2e
def test_real_train_and_campaign_make_one_journalled_evaluation(tmp_path, monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    data = tmp_path / "data"
    gen = [sys.executable, "-m", "groundstation", "dataset", "synth", "--n", "8", "--seed", "0"]
    subprocess.run(
        [*gen, "--out", str(data), "--no-progress"], cwd=REPO, env=cli_env(), check=True, timeout=120
    )
    monkeypatch.chdir(REPO)
    over = {
        "objective": "landing", "conditions": ["day"], "trials": 1, "init_points": 1, "iterations": 0,
        "baseline": False, "seed": 2, "landing.data": str(data), "landing.init_model": "models/helipad.pt",
        "landing.train_extra_args": ["--no-progress", "--epochs", "1"], "landing.campaign_extra_args": TINY_CAMPAIGN,
        "landing.step_timeout_s": 400,
    }  # fmt: skip
    study = tmp_path / "s"
    out = run_study(study, None, over)
    assert out.evaluations == 1 and out.new_evaluations == 1
    rec = journal_records(study, "eval")[0]
    job = Path(rec["job_dir"])
    train = json.loads((job / "train.json").read_text())
    assert Path(rec["model"]) == Path(train["checkpoint"]).resolve() and Path(rec["model"]).is_file()
    assert train["scale"] == pytest.approx(rec["params"]["scale"])
    assert train["brightness"] == pytest.approx(rec["params"]["brightness"])
    campaign = json.loads((job / "campaign_day.json").read_text())
    assert campaign["complete"] is True and campaign["seed"] == 2
    day = rec["conditions"]["day"]
    assert day["trials"] == 1 and day["successes"] == campaign["successes"]
    assert rec["objective"] == campaign["success_rate"] and rec["timings"]["train_s"] > 0
    stamps = {p: p.stat().st_mtime_ns for p in (job / "train.json", job / "campaign_day.json")}
    again = run_study(study, None, {})
    assert again.new_evaluations == 0 and len(journal_records(study, "eval")) == 1
    results, extra = landing_job(StudyStore(study).settings(), rec["params"], job)  # the job itself, rerun
    assert extra["train_reused"] and results["day"].reused
    assert results["day"].success_rate == day["success_rate"]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # nothing rerun
