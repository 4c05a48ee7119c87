"""The paper's protocol end to end (``bo_service experiment`` / ``reproduce``), on the BO service's synthetic
objective and through the ground-station stub: schema, statistics, resume after kill -9, reproduce."""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
from pathlib import Path

import pytest

from bo_service.__main__ import main
from bo_service.experiment import run_experiment
from bo_service.experiment_report import TARGET_SUCCESS, mcnemar_exact, side
from bo_service.runner import StopReason
from tests.bo_service.cli_helpers import REPO, STUB, cli_env, journal_records, start_cli

INIT, ITER, N_VAL = 3, 3, 12
CONDITIONS = ["day", "night", "night_rain"]
SCHEMA_KEYS = {
    "conditions", "confidence_probe", "best_params", "best_evaluation", "best_model_sha256", "study_seed",
    "validation_seed", "evaluations", "stopped",
}  # fmt: skip
TIMING_KEYS = {"t_unix", "wall_s", "wall_time_s", "job_s", "suggest_s", "timings", "reused", "job_dir"}


def _args(out: Path, delay_s: float = 0.0, *extra: str) -> list[str]:
    return [
        "experiment", "--out", str(out), "--objective", "synthetic",
        "--set", f"init_points={INIT}", "--set", f"iterations={ITER}", "--set", f"validation_trials={N_VAL}",
        "--set", "synthetic.noise=binomial", "--set", f"synthetic.delay_s={delay_s}",
        "--set", "stop.acq_gain_eps=0", "--set", "analysis.grid_n=9", "--set", "gp.n_restarts=1", *extra,
    ]  # fmt: skip


def _strip(obj):
    """A record without the fields that depend on timing."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in TIMING_KEYS}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def _journals(out: Path) -> tuple[list, list]:
    exp = [_strip(r) for r in journal_records(out)]
    evals = sorted((_strip(r) for r in journal_records(out / "study", "eval")), key=lambda r: r["index"])
    return exp, evals


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """One uninterrupted synthetic experiment, run in this process."""
    out = tmp_path_factory.mktemp("exp") / "reference"
    assert main(_args(out)) == 0
    return out


def test_mcnemar_and_wilson_known_values():
    # b = 1 success->failure, c = 6 failure->success: p = 2 * P(X <= 1 | 7, 1/2) = 2 * 8/128.
    before = [True] + [False] * 6 + [True] * 3
    after = [False] + [True] * 6 + [True] * 3
    assert mcnemar_exact(before, after) == {"b": 1, "c": 6, "p": pytest.approx(0.125)}
    assert mcnemar_exact([False] * 10, [True] * 10)["p"] == pytest.approx(2 * 0.5**10)
    assert mcnemar_exact([True, False], [True, False]) == {"b": 0, "c": 0, "p": 1.0}  # no discordant pair
    assert mcnemar_exact([True] * 5 + [False] * 5, [False] * 5 + [True] * 5)["p"] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        mcnemar_exact([True], [True, False])
    # Wilson 95% intervals (z = 1.96): 5/10 -> 23.7%-76.3%, 0/10 -> 0-27.8%, 50/50 -> 92.9%-100%.
    for k, n, lo, hi in ((5, 10, 0.23659, 0.76341), (0, 10, 0.0, 0.27753), (50, 50, 0.92865, 1.0)):
        s = side({"successes": float(k), "trials": n})
        assert s["successes"] == k and s["trials"] == n
        assert s["ci95"] == [pytest.approx(lo, abs=1e-5), pytest.approx(hi, abs=1e-5)]


def test_synthetic_protocol_end_to_end_and_schema(reference, capsys):
    results = json.loads((reference / "results.json").read_text())
    assert set(results) == SCHEMA_KEYS and list(results["conditions"]) == CONDITIONS
    evals = journal_records(reference / "study", "eval")
    assert (
        results["evaluations"] == len(evals) == INIT + ITER and results["stopped"] == StopReason.BUDGET.value
    )
    assert results["study_seed"] != results["validation_seed"]
    assert (
        capsys.readouterr() is not None and main(["best", "--study", str(reference / "study"), "--json"]) == 0
    )
    best = json.loads(capsys.readouterr().out)
    assert results["best_evaluation"] == best["index"] and results["best_params"] == best["params"]
    exp = journal_records(reference)
    assert [(r["type"], r.get("phase"), r.get("condition")) for r in exp] == [
        *(("campaign", "baseline", c) for c in CONDITIONS), ("study", None, None),
        *(("campaign", "validation", c) for c in CONDITIONS), ("report", None, None),
    ]  # fmt: skip
    by = {(r.get("phase"), r.get("condition")): r for r in exp}
    for c in CONDITIONS:
        row = results["conditions"][c]
        assert set(row) == {"baseline", "after_bo", "mcnemar_p"}
        base, after = by[("baseline", c)], by[("validation", c)]
        assert (
            base["params"] == {"scale": 0.0, "brightness": 0.0} and after["params"] == results["best_params"]
        )
        for name, rec in (("baseline", base), ("after_bo", after)):
            s = row[name]
            assert set(s) == {"successes", "trials", "ci95"} and s["trials"] == N_VAL
            assert s["successes"] == sum(t["success"] for t in rec["result"]["per_trial"])
            assert s["ci95"][0] <= s["successes"] / N_VAL <= s["ci95"][1]
        pairs = [
            (x["success"], y["success"])
            for x, y in zip(base["result"]["per_trial"], after["result"]["per_trial"], strict=True)
        ]
        assert row["mcnemar_p"] == pytest.approx(
            mcnemar_exact([x for x, _ in pairs], [y for _, y in pairs])["p"]
        )
        assert results["confidence_probe"][c] == {
            "baseline": None,
            "after_bo": None,
        }  # no probe without campaigns
    # The bump's floor is at the baseline point: the best parameters must do better, by day at least.
    assert (
        results["conditions"]["day"]["after_bo"]["successes"]
        > results["conditions"]["day"]["baseline"]["successes"]
    )
    md = (reference / "results.md").read_text()
    assert "| day | 50% -> 70% |" in md and "McNemar" in md and "## Wall time per phase" in md
    missed = [
        c for c in CONDITIONS if results["conditions"][c]["after_bo"]["successes"] / N_VAL < TARGET_SUCCESS[c]
    ]
    assert ("## Targets missed, and why" in md) == bool(missed)
    for c in missed:
        assert f"- **{c}, landing " in md
    for c in CONDITIONS:
        assert (reference / "plots" / f"posterior_{c}.png").stat().st_size > 10_000
        assert f"plots/contour_{c}.png" in md
    analysis = json.loads((reference / "analysis.json").read_text())
    assert analysis["day_only"]["condition"] == "day" and 0.0 <= analysis["shared_region"]["fraction"] <= 1.0
    assert [t["index"] for t in analysis["trace"]] == list(range(INIT + ITER))


def _wait_for(out: Path, ready, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        exp = journal_records(out) if (out / "journal.jsonl").exists() else []
        study = out / "study" / "journal.jsonl"
        evals = journal_records(out / "study") if study.exists() else []
        if ready(exp, evals):
            return
        time.sleep(0.02)
    pytest.fail("the experiment never reached the kill point")


KILL_POINTS = {
    # after the first baseline campaign, in the middle of the baseline phase
    "baseline": lambda exp, ev: sum(r["type"] == "campaign" for r in exp) == 1,
    # while a GP-UCB evaluation is in flight
    "study": lambda exp, ev: (
        len({r["index"] for r in ev if r["type"] == "eval"}) >= INIT + 1
        and {r["index"] for r in ev if r["type"] == "start"} - {r["index"] for r in ev if r["type"] == "eval"}
    ),
    # in the middle of the validation phase
    "validation": lambda exp, ev: any(r.get("phase") == "validation" for r in exp),
}


@pytest.mark.parametrize("phase", list(KILL_POINTS))
def test_kill_mid_phase_then_resume_gives_the_uninterrupted_journal(reference, tmp_path, phase):
    out = tmp_path / "killed"
    proc = start_cli(_args(out, 0.3))
    try:
        _wait_for(out, KILL_POINTS[phase])
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        before = journal_records(out)
        assert not any(r["type"] == "report" for r in before)
        # The rest in two pieces: a wall-time budget that stops after the next job, then to the end.
        piece = start_cli(_args(out, 0.3, "--max-wall-time-s", "0.2"))
        text, err = piece.communicate(timeout=120)
        assert piece.returncode == 0, err
        assert "stopped at phase" in text or "finished" in text
        rest = start_cli(_args(out, 0.3))
        text, err = rest.communicate(timeout=120)
        assert rest.returncode == 0, err
        assert "finished" in text
    finally:
        if proc.poll() is None:
            proc.kill()
    assert journal_records(out)[: len(before)] == before  # finished work kept, not redone
    assert _journals(out) == _journals(reference)
    assert json.loads((out / "results.json").read_text()) == json.loads(
        (reference / "results.json").read_text()
    )


def test_sigterm_stops_a_piece_politely_and_the_rest_resumes(reference, tmp_path):
    """SIGTERM (as Ctrl-C) ends the piece with a recorded 'interrupted' line and exit 130; the job in flight
    is redone by the next invocation, which gives the uninterrupted journal."""
    out = tmp_path / "terminated"
    proc = start_cli(_args(out, 0.3))
    try:
        _wait_for(out, KILL_POINTS["study"])
        os.kill(proc.pid, signal.SIGTERM)
        text, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted by SIGTERM" in text
    pieces = [json.loads(line) for line in (out / "pieces.jsonl").read_text().splitlines()]
    assert pieces[-1]["status"].startswith("interrupted (SIGTERM)") and pieces[-1]["new_jobs"] > 0
    assert "interrupted (SIGTERM)" in (out / "progress.md").read_text()
    assert main(_args(out, 0.3)) == 0
    assert _journals(out) == _journals(reference)


def test_bad_or_changed_settings_are_refused(reference, tmp_path, capsys):
    fresh = tmp_path / "fresh"
    assert main(_args(fresh, 0.0, "--set", "validation_seed=0")) == 2  # study_seed is 0 too
    assert "must differ" in capsys.readouterr().err and not fresh.exists()
    assert main(_args(fresh, 0.0, "--set", "validation_trails=5")) == 2
    assert "validation_trails" in capsys.readouterr().err and not fresh.exists()
    settings = (reference / "experiment.json").read_text()
    assert main(_args(reference, 0.0, "--set", "validation_trials=13")) == 2
    err = capsys.readouterr().err
    assert "validation_trials" in err and "fixed for this experiment" in err
    assert (reference / "experiment.json").read_text() == settings
    landing = ["experiment", "--out", str(fresh), "--set", f"data={tmp_path / 'no_data'}"]
    assert (
        main(landing) == 2
    )  # the landing objective needs its dataset (and the model) before anything starts
    assert "no_data" in capsys.readouterr().err and not fresh.exists()
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.txt").write_text("not an experiment")
    assert main(_args(tmp_path / "other")) == 2
    assert "not an experiment" in capsys.readouterr().err


def test_reproduce_matches_the_record_and_catches_a_tampered_one(reference, tmp_path, capsys):
    import shutil

    out = tmp_path / "copy"
    shutil.copytree(reference, out)
    k = json.loads((out / "results.json").read_text())["best_evaluation"]
    assert main(["reproduce", "--out", str(out), "--evaluation", str(k), "--trials", "6"]) == 0
    assert "reproduced" in capsys.readouterr().out
    journal = out / "study" / "journal.jsonl"
    lines = journal.read_text().splitlines()
    for i, line in enumerate(lines):
        rec = json.loads(line)
        if rec["type"] == "eval" and rec["index"] == k:
            trial = rec["conditions"]["night"]["per_trial"][4]
            trial["success"] = not trial["success"]
            lines[i] = json.dumps(rec)
    journal.write_text("\n".join(lines) + "\n")
    assert main(["reproduce", "--out", str(out), "--evaluation", str(k), "--trials", "6"]) == 1
    text = capsys.readouterr().out
    assert "MISMATCH night trial 4: success" in text and "NOT reproduced" in text
    assert (
        main(["reproduce", "--out", str(out), "--evaluation", str(k), "--trials", "4"]) == 0
    )  # before trial 4
    assert main(["reproduce", "--out", str(out), "--evaluation", "99"]) == 2


def test_landing_protocol_through_the_ground_station_stub(tmp_path, monkeypatch, capsys):
    """Baseline and validation fly the base and the best checkpoint on the validation seed (paired),
    the study trains, reproduce retrains and checks weights_sha256; a tampered train report fails it."""
    base = tmp_path / "helipad.pt"
    base.write_text("{}")
    (tmp_path / "data").mkdir()
    calls = tmp_path / "calls.jsonl"
    monkeypatch.setenv("BO_STUB_CALLS", str(calls))
    monkeypatch.delenv("BO_STUB_FAIL", raising=False)
    out = tmp_path / "exp"
    over = {
        "objective": "landing", "conditions": ["day", "night"], "model": str(base), "data": str(tmp_path / "data"),
        "command": [sys.executable, str(STUB)], "validation_trials": 20, "study_trials": 8, "validation_seed": 5,
        "study_seed": 9, "init_points": 2, "iterations": 2, "step_timeout_s": 60, "analysis.grid_n": 9,
        "gp.n_restarts": 1,
    }  # fmt: skip
    outcome = run_experiment(out, None, over)
    assert outcome.finished and outcome.new_jobs == 2 + 4 + 2
    c = [json.loads(line) for line in calls.read_text().splitlines()]
    flag = lambda a, name: a[a.index(name) + 1]  # noqa: E731
    campaigns = [a for a in c if a[0] == "campaign"]
    assert all("--resume" in a for a in campaigns)
    val = [a for a in campaigns if flag(a, "--seed") == "5"]
    assert len(val) == 4 and {flag(a, "--trials") for a in val} == {"20"}
    assert {flag(a, "--model") for a in val} == {str(base), str(out / "best" / "model.pt")}
    assert {flag(a, "--seed") for a in c if a[0] == "train"} == {"9"}
    results = json.loads((out / "results.json").read_text())
    k = results["best_evaluation"]
    best_ckpt = out / "study" / "jobs" / f"{k:04d}" / "model.pt"
    assert (out / "best" / "model.pt").read_bytes() == best_ckpt.read_bytes()
    from groundstation.campaign.report import file_sha256

    assert results["best_model_sha256"] == file_sha256(out / "best" / "model.pt")
    trained = json.loads(best_ckpt.read_text())
    assert math.isclose(trained["scale"], results["best_params"]["scale"])
    assert (out / ".gitignore").read_text().count("truth.csv") == 1

    n_calls = len(c)
    assert main(["reproduce", "--out", str(out), "--evaluation", str(k), "--trials", "3"]) == 0
    again = [json.loads(line) for line in calls.read_text().splitlines()][n_calls:]
    assert [a[0] for a in again] == ["train", "campaign", "campaign"]
    assert {flag(a, "--trials") for a in again if a[0] == "campaign"} == {"3"}
    assert not any("--set" in a for a in again)  # the stub's campaigns wrote no configs to re-fly with
    # a real campaign writes its effective companion config; reproduce flies with it, not today's defaults
    flown = out / "study" / "jobs" / f"{k:04d}" / "campaign_night" / "configs" / "worker0_companion.yaml"
    flown.parent.mkdir(parents=True)
    flown.write_text("detector: {min_confidence: 0.25}\n")
    n_calls = len(calls.read_text().splitlines())
    assert main(["reproduce", "--out", str(out), "--evaluation", str(k), "--trials", "3"]) == 0
    again = [json.loads(line) for line in calls.read_text().splitlines()][n_calls:]
    assert all(flag(a, "--set") == f"processes.companion_config={flown.resolve()}" for a in again[1:])

    # ship: the best evaluation retrained (one more train call), installed with its provenance
    shipped = tmp_path / "models" / "robust.pt"
    n_calls = len(calls.read_text().splitlines())
    assert (
        main(["ship", "--out", str(out), "--to", str(tmp_path / "robust.onnx")]) == 2
    )  # not a checkpoint path
    assert main(["ship", "--out", str(out), "--to", str(shipped)]) == 0
    again = [json.loads(line) for line in calls.read_text().splitlines()][n_calls:]
    assert [a[0] for a in again] == ["train"] and flag(again[0], "--seed") == "9"
    assert math.isclose(float(flag(again[0], "--scale")), results["best_params"]["scale"])
    assert shipped.read_bytes() == (out / "best" / "model.pt").read_bytes()
    prov = json.loads(shipped.with_suffix(".json").read_text())
    assert prov["evaluation"] == k and prov["rebuilt"] and prov["params"] == results["best_params"]
    assert prov["validation"]["day"] == results["conditions"]["day"]["after_bo"]
    assert prov["file_sha256"] == file_sha256(shipped) and prov["weights_sha256"] == "0" * 64
    assert (shipped.parent / prov["experiment"]).resolve() == out.resolve()  # relative: no machine's paths
    shipped.unlink()
    assert main(["ship", "--out", str(out), "--to", str(shipped), "--no-rebuild"]) == 0
    assert len(calls.read_text().splitlines()) == n_calls + 1  # no training
    assert shipped.read_bytes() == (out / "best" / "model.pt").read_bytes()

    train = out / "study" / "jobs" / f"{k:04d}" / "train.json"
    train.write_text(json.dumps({**json.loads(train.read_text()), "weights_sha256": "f" * 64}))
    capsys.readouterr()
    assert main(["reproduce", "--out", str(out), "--evaluation", str(k), "--trials", "3"]) == 1
    assert "MISMATCH weights_sha256" in capsys.readouterr().out
    shipped.unlink()
    assert main(["ship", "--out", str(out), "--to", str(shipped)]) == 1  # rebuilt 0..0, recorded f..f
    assert "MISMATCH" in capsys.readouterr().out and not shipped.exists()  # nothing installed


def test_ship_refuses_an_unfinished_or_synthetic_experiment(reference, tmp_path, capsys):
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "experiment.json").write_text(json.dumps({"objective": "landing"}))
    to = str(tmp_path / "m.pt")
    for argv, why in (
        (["ship", "--out", str(tmp_path / "none"), "--to", to], "no experiment.json"),
        (["ship", "--out", str(unfinished), "--to", to], "no results.json"),
        (["ship", "--out", str(reference), "--to", to], "'synthetic'"),
    ):
        assert main(argv) == 2, argv
        assert why in capsys.readouterr().err
    assert not (tmp_path / "m.pt").exists()


def test_torn_last_journal_line_is_skipped_and_its_job_rerun(reference, tmp_path):
    import shutil

    out = tmp_path / "torn"
    shutil.copytree(reference, out)
    journal = out / "journal.jsonl"
    lines = journal.read_text().splitlines()
    assert json.loads(lines[-1])["type"] == "report" and json.loads(lines[-2])["phase"] == "validation"
    journal.write_text(
        "\n".join(lines[:-2]) + "\n" + lines[-2][: len(lines[-2]) // 2]
    )  # power lost mid-write
    assert main(_args(out)) == 0
    assert _journals(out) == _journals(reference)  # the torn line skipped, the lost job journalled again
    raw = journal.read_text().splitlines()
    assert raw[len(lines) - 2] == lines[-2][: len(lines[-2]) // 2]  # kept as it was, fenced by a newline
    assert json.loads((out / "results.json").read_text()) == json.loads(
        (reference / "results.json").read_text()
    )


TINY_CAMPAIGN = [
    "--no-progress", "--resume", "--workers", "1", "--set", "start.half_range_xy_m=3.0",
    "--set", "start.height_min_m=8.0", "--set", "start.height_max_m=10.0", "--set", "trial.timeout_sim_s=20",
    "--set", "trial.hung_wall_s=60",
]  # fmt: skip


@pytest.mark.e2e
def test_tiny_real_protocol_and_reproduce(tmp_path, monkeypatch, capsys):
    """The real train and campaign (SITL + companion as processes), one trial per campaign from 8-10 m:
    the plumbing of every phase, the probe, the paired seeds, and reproduce against a real record."""
    import subprocess

    data = tmp_path / "data"
    gen = [
        sys.executable,
        "-m",
        "groundstation",
        "dataset",
        "synth",
        "--n",
        "8",
        "--seed",
        "0",
        "--no-progress",
    ]
    subprocess.run([*gen, "--out", str(data)], cwd=REPO, env=cli_env(), check=True, timeout=120)
    monkeypatch.chdir(REPO)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    out = tmp_path / "exp"
    sets = {
        "conditions": "[day]", "data": str(data), "validation_seed": "7", "validation_trials": "1",
        "study_seed": "3", "study_trials": "1", "init_points": "2", "iterations": "0", "step_timeout_s": "900",
        "train_extra_args": "[--no-progress, --epochs, '1']", "campaign_extra_args": json.dumps(TINY_CAMPAIGN),
        "analysis.grid_n": "9",
    }  # fmt: skip
    argv = ["experiment", "--out", str(out)] + [a for k, v in sets.items() for a in ("--set", f"{k}={v}")]
    assert main(argv) == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results) == SCHEMA_KEYS and results["evaluations"] == 2
    assert all(v is not None for v in results["confidence_probe"]["day"].values())  # the real probe ran
    by = {r.get("phase"): r for r in journal_records(out) if r["type"] == "campaign"}
    assert by["validation"]["model_sha256"] == results["best_model_sha256"]
    assert (
        by["baseline"]["result"]["per_trial"][0]["sim_seed"]
        == by["validation"]["result"]["per_trial"][0]["sim_seed"]
    )
    k = results["best_evaluation"]
    capsys.readouterr()
    assert main(["reproduce", "--out", str(out), "--evaluation", str(k), "--trials", "1"]) == 0, (
        capsys.readouterr().out
    )


def test_every_piece_is_recorded_with_its_code_and_progress_is_written(tmp_path):
    out = tmp_path / "pieces"
    piece = start_cli(_args(out, 0.3, "--max-wall-time-s", "0.2"))
    text, err = piece.communicate(timeout=120)
    assert piece.returncode == 0 and "stopped at phase" in text, err
    progress = (out / "progress.md").read_text()
    assert "# The paper's experiment: progress" in progress and "Phases done:" in progress
    assert "| day |" in progress and "commit `" in progress
    assert main(_args(out, 0.3)) == 0
    pieces = [json.loads(line) for line in (out / "pieces.jsonl").read_text().splitlines()]
    assert pieces[0]["status"].startswith("stopped at phase") and pieces[1]["status"] == "finished"
    assert all(len(p["git_commit"]) == 40 and isinstance(p["git_dirty"], bool) for p in pieces)
    assert pieces[1]["new_jobs"] > 0 and pieces[0]["max_wall_time_s"] == 0.2
    prog = json.loads((out / "progress.json").read_text())
    assert prog["phases_done"] == ["baseline", "study", "validation"]
    assert prog["study"]["evaluations"] == INIT + ITER and len(prog["pieces"]) == 2
    assert set(prog["campaigns"]["baseline"]) == set(CONDITIONS)
    assert (out / "progress.png").stat().st_size > 10_000 and "](progress.png)" in (
        out / "progress.md"
    ).read_text()
    # a line put back by hand (its piece's own was lost) says so on the page
    from bo_service.experiment import Experiment
    from bo_service.experiment_config import experiment_from_json
    from bo_service.experiment_progress import progress_json, render_progress

    with (out / "pieces.jsonl").open("a") as f:
        f.write(json.dumps({**pieces[0], "written_by_hand": "lost in a checkout"}) + "\n")
    exp = Experiment(out)
    cfg = experiment_from_json(json.loads(exp.settings_path.read_text()), str(exp.settings_path))
    assert "(line written by hand: lost in a checkout)" in render_progress(cfg, progress_json(exp, cfg))


def _stub_landing_experiment(tmp_path: Path, monkeypatch) -> tuple[Path, dict]:
    """A day-only landing experiment on the ground-station stub (its folder and its settings)."""
    base = tmp_path / "helipad.pt"
    base.write_text("{}")
    (tmp_path / "data").mkdir()
    monkeypatch.setenv("BO_STUB_CALLS", str(tmp_path / "calls.jsonl"))
    monkeypatch.delenv("BO_STUB_FAIL", raising=False)
    out = tmp_path / "exp"
    over = {
        "objective": "landing", "conditions": ["day"], "model": str(base), "data": str(tmp_path / "data"),
        "command": [sys.executable, str(STUB)], "validation_trials": 4, "study_trials": 4, "validation_seed": 5,
        "study_seed": 9, "init_points": 2, "iterations": 1, "step_timeout_s": 60, "analysis.grid_n": 9,
        "gp.n_restarts": 1,
    }  # fmt: skip
    return out, over


def test_a_missing_best_checkpoint_is_rebuilt_and_checked_when_the_study_stops(tmp_path, monkeypatch):
    """A fresh clone lacks study/jobs/*/model.pt (not committed): the study's stop rebuilds the best one
    into ship/NNNN and checks its weights; a record that does not match stops the piece."""
    from bo_service.experiment import BEST_MODEL, ExperimentRunner, JobError, open_experiment

    out, over = _stub_landing_experiment(tmp_path, monkeypatch)
    assert run_experiment(out, None, over).finished
    exp, cfg = open_experiment(out, None, {})
    k = exp.records("study")[0]["best_evaluation"]
    want = exp.records("study")[0]["best_model_sha256"]
    (exp.study.job_dir(k) / "model.pt").unlink()
    (out / BEST_MODEL).unlink()
    rec = ExperimentRunner(exp, cfg)._study_record("budget")
    assert rec["best_model_sha256"] == want and (out / "ship" / f"{k:04d}" / "model.pt").is_file()
    train = exp.study.job_dir(k) / "train.json"
    train.write_text(json.dumps({**json.loads(train.read_text()), "weights_sha256": "f" * 64}))
    import shutil

    shutil.rmtree(out / "ship")
    with pytest.raises(JobError, match="rebuilt with weights_sha256 0+, the study recorded f+"):
        ExperimentRunner(exp, cfg)._study_record("budget")


@pytest.mark.parametrize("study_numerics", [None, {"machine": "x86_64", "cpu": "another", "env": {},
                                                    "torch": "stub", "torch_cpu_capability": "AVX512",
                                                    "torch_threads": 1}])  # fmt: skip
def test_a_best_checkpoint_trained_on_another_kernel_path_is_retrained_here_and_said_so(
    tmp_path, monkeypatch, study_numerics
):
    """The best evaluation trained on another CPU kernel path (or before the path was recorded) cannot
    be rebuilt bit for bit here: its recipe is trained again, validated, and the study record, results.md
    and ship all carry both weights; ship rebuilds the validated ones."""
    from bo_service.experiment import BEST_MODEL, open_experiment
    from bo_service.experiment_ship import ship

    out, over = _stub_landing_experiment(tmp_path, monkeypatch)
    assert run_experiment(out, None, over).finished
    # as if the study had been flown elsewhere: no checkpoint kept, and the best one's train report names
    # another kernel path (or none); the journal is taken back to the study's end
    journal = out / "journal.jsonl"
    kept = [line for line in journal.read_text().splitlines()
            if json.loads(line).get("type") == "campaign" and json.loads(line).get("phase") == "baseline"]  # fmt: skip
    journal.write_text("".join(f"{line}\n" for line in kept))
    exp, _cfg = open_experiment(out, None, {})
    from bo_service.analysis import best_record

    k = best_record(exp.study.settings(), exp.study.read())["index"]
    for ckpt in exp.study.root.glob("jobs/*/model.pt"):
        ckpt.unlink()
    (out / BEST_MODEL).unlink()
    train = exp.study.job_dir(k) / "train.json"
    recorded = {**json.loads(train.read_text()), "weights_sha256": "f" * 64}
    if study_numerics is None:
        recorded.pop("numerics")
    else:
        recorded["numerics"] = study_numerics
    train.write_text(json.dumps(recorded))
    assert run_experiment(out, None, over).finished
    (rec,) = exp.records("study")
    assert rec["retrained"]["study_weights_sha256"] == "f" * 64
    assert rec["weights_sha256"] == rec["retrained"]["weights_sha256"] == "0" * 64
    assert rec["retrained"]["study_numerics"] == study_numerics
    assert (out / BEST_MODEL).read_bytes() == (out / "ship" / f"{k:04d}" / "model.pt").read_bytes()
    md = (out / "results.md").read_text()
    assert f"evaluation {k}'s recipe trained again" in md and "f" * 64 in md and "0" * 64 in md
    shipped = tmp_path / "shipped.pt"
    outcome = ship(out, shipped)
    assert outcome.ok, outcome.mismatches
    assert shipped.read_bytes() == (out / BEST_MODEL).read_bytes()


def test_where_failed_trials_end_names_the_part_that_fails(tmp_path):
    """A campaign's failed trials sorted by where they ended (the report and the companion's files beside
    it), and the part of the loop results.md names for a missed target."""
    from bo_service.experiment import Experiment
    from bo_service.experiment_markdown import _failing_part, _failure_text
    from bo_service.experiment_report import failure_kinds

    exp = Experiment(tmp_path)
    out = tmp_path / "validation" / "night_rain" / "campaign_night_rain"
    (out / "configs").mkdir(parents=True)
    (out / "logs").mkdir()
    (out / "configs" / "worker0_companion.yaml").write_text("mission:\n  search_height_m: 60.0\n")
    for w, (frames, search) in enumerate([(1000, 990), (1000, 1000)]):
        (out / "logs" / f"worker{w}_companion_stats.json").write_text(
            json.dumps({"frames": frames, "search_frames": search})
        )
    trials = [
        {"success": True, "outcome": "landed", "final_pos_ned_m": [0, 0, 0]},
        *({"success": False, "outcome": "timeout", "final_pos_ned_m": [5, 5, -60.4]} for _ in range(3)),
        {"success": False, "outcome": "timeout", "final_pos_ned_m": [5, 5, -30.0]},
        {"success": False, "outcome": "landed", "final_pos_ned_m": [9, 0, 0]},
        {"success": False, "outcome": "crash"},
    ]
    report = out.with_suffix(".json")
    report.write_text(json.dumps({"trials": trials, "success_radius_xy_m": 1.0}))
    f = failure_kinds(exp, {"result": {"report": str(report.relative_to(tmp_path))}})
    assert (
        f["failed"] == 6 and f["search_height_m"] == 60.0 and f["search_frame_share"] == pytest.approx(0.995)
    )
    assert f["kinds"] == {"held_at_search_height": 3, "timeout_elsewhere": 1, "landed_off_pad": 1, "crash": 1}
    assert _failing_part(f).startswith("detection")
    text = _failure_text(f)
    assert text.startswith("3 timed out holding at the 60 m search height") and "1 ended as crash" in text
    assert "99.5% of its frames searching" in text
    assert _failing_part({"failed": 2, "kinds": {"landed_off_pad": 2}}).startswith("the final approach")
    assert _failing_part({"failed": 3, "kinds": {"timeout_elsewhere": 2, "crash": 1}}).startswith(
        "the descent"
    )
