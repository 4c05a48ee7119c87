"""The landing job's subprocess and idempotency logic, run against a real child process per step.

The child is ``groundstation_stub.py`` (interface 6's command lines and reports only, see its
docstring), so these tests exercise the runner, not the detector or the simulator.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bo_service.config import load_study_config
from bo_service.landing import JobError, landing_job
from bo_service.runner import run_study
from tests.bo_service.cli_helpers import STUB, journal_records


@pytest.fixture
def landing_over(tmp_path, monkeypatch):
    base = tmp_path / "helipad.pt"
    base.write_text("{}")
    (tmp_path / "data").mkdir()
    calls = tmp_path / "calls.jsonl"
    monkeypatch.setenv("BO_STUB_CALLS", str(calls))
    monkeypatch.delenv("BO_STUB_FAIL", raising=False)
    over = {
        "objective": "landing",
        "conditions": ["day", "night"],
        "trials": 8,
        "seed": 4,
        "landing.command": ["{python}", str(STUB)],
        "landing.init_model": str(base),
        "landing.data": str(tmp_path / "data"),
        "landing.step_timeout_s": 60,
    }
    return over, calls


def _calls(path: Path) -> list[list[str]]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def _flag(argv: list[str], name: str) -> str:
    return argv[argv.index(name) + 1]


def test_landing_study_trains_then_campaigns_each_condition(tmp_path, landing_over):
    over, calls = landing_over
    out = run_study(tmp_path / "s", None, {**over, "init_points": 2, "iterations": 1})
    assert out.evaluations == 3
    c = _calls(calls)
    trains = [a for a in c if a[0] == "train"]
    campaigns = [a for a in c if a[0] == "campaign"]
    assert len(trains) == 3 and len(campaigns) == 2 * 4  # 3 evaluations + the baseline, 2 conditions each
    assert {_flag(a, "--seed") for a in trains + campaigns} == {"4"}  # common random numbers
    assert {_flag(a, "--trials") for a in campaigns} == {"8"}
    base = journal_records(tmp_path / "s", "baseline")[0]
    assert base["model"] == over["landing.init_model"] and set(base["conditions"]) == {"day", "night"}
    for rec in journal_records(tmp_path / "s", "eval"):
        assert Path(rec["model"]).is_file() and rec["model"].startswith(str(tmp_path / "s" / "jobs"))
        train_args = next(a for a in trains if _flag(a, "--out") == rec["job_dir"])
        assert float(_flag(train_args, "--scale")) == rec["params"]["scale"]
        rates = []
        for cond, r in rec["conditions"].items():
            report = json.loads(Path(r["report"]).read_text())
            assert r["trials"] == 8 and r["successes"] == round(report["success_rate"] * 8)
            assert all(set(t) == {"trial", "success"} for t in r["per_trial"])  # scalars kept, lists dropped
            assert cond in Path(r["report"]).name
            rates.append(r["success_rate"])
        assert rec["objective"] == pytest.approx(sum(rates) / 2)


def test_rerun_after_a_crashed_campaign_reuses_finished_steps(tmp_path, landing_over, monkeypatch):
    over, calls = landing_over
    cfg = load_study_config(None, over)
    job = tmp_path / "job"
    monkeypatch.setenv("BO_STUB_FAIL", "campaign:night")
    with pytest.raises(JobError, match=r"(?s)campaign night: exit status 3.*simulated crash"):
        landing_job(cfg, {"scale": 0.7, "brightness": 0.6}, job)
    first = _calls(calls)
    assert [a[0] for a in first] == ["train", "campaign", "campaign"]
    results, extra = landing_job(cfg, {"scale": 0.7, "brightness": 0.6}, job)
    second = _calls(calls)[len(first) :]
    assert [(a[0], _flag(a, "--condition")) for a in second] == [("campaign", "night")]  # only the lost step
    assert extra["train_reused"] and results["day"].reused and not results["night"].reused
    again, _ = landing_job(cfg, {"scale": 0.7, "brightness": 0.6}, job)
    assert len(_calls(calls)) == len(first) + 1  # a finished job starts no process at all
    assert {c: r.success_rate for c, r in again.items()} == {c: r.success_rate for c, r in results.items()}


def test_half_written_train_report_is_redone(tmp_path, landing_over, monkeypatch):
    over, calls = landing_over
    cfg = load_study_config(None, over)
    job = tmp_path / "job"
    monkeypatch.setenv("BO_STUB_FAIL", "train:torn")
    with pytest.raises(JobError, match="train: exit status 9"):
        landing_job(cfg, {"scale": 0.2, "brightness": 0.9}, job)
    with pytest.raises(json.JSONDecodeError):  # a torn report is left behind
        json.loads((job / "train.json").read_text())
    results, extra = landing_job(cfg, {"scale": 0.2, "brightness": 0.9}, job)
    assert not extra["train_reused"] and json.loads((job / "train.json").read_text())["checkpoint"]
    c = _calls(calls)
    assert [a[0] for a in c] == ["train", "train", "campaign", "campaign"]
    assert {_flag(a, "--model") for a in c[2:]} == {extra["model"]} and set(results) == {"day", "night"}


def test_failed_job_is_not_journalled_and_the_study_resumes(tmp_path, landing_over, monkeypatch):
    over, calls = landing_over
    study = tmp_path / "s"
    monkeypatch.setenv("BO_STUB_FAIL", "campaign:night")
    with pytest.raises(JobError):
        run_study(study, None, {**over, "init_points": 1, "iterations": 0})
    assert journal_records(study, "baseline") == [] and journal_records(study, "eval") == []
    run_study(study, None, {})
    assert len(journal_records(study, "baseline")) == 1 and len(journal_records(study, "eval")) == 1
    base_day = [a for a in _calls(calls) if a[0] == "campaign" and _flag(a, "--condition") == "day"
                and _flag(a, "--model") == over["landing.init_model"]]  # fmt: skip
    assert len(base_day) == 1  # the baseline's finished day campaign was reused on resume


def test_report_of_an_interrupted_campaign_is_redone(tmp_path, landing_over):
    over, calls = landing_over
    cfg = load_study_config(None, {**over, "conditions": ["day"]})
    job = tmp_path / "job"
    landing_job(cfg, {"scale": 0.5, "brightness": 0.5}, job)
    report = json.loads((job / "campaign_day.json").read_text())
    partial = {**report, "complete": False, "trials": report["trials"][:3], "success_rate": 1.0}
    (job / "campaign_day.json").write_text(json.dumps(partial))  # what an interrupted campaign leaves
    results, extra = landing_job(cfg, {"scale": 0.5, "brightness": 0.5}, job)
    assert [a[0] for a in _calls(calls)] == ["train", "campaign", "campaign"]  # train reused, campaign redone
    assert extra["train_reused"] and results["day"].trials == 8
    assert results["day"].success_rate == report["success_rate"]
