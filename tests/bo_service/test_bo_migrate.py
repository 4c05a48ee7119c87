"""Separated suggestions (``acquisition.min_separation``) and the explicit migration of a study under way.

The first test replays the committed paper study: its evaluations 10-12 re-flew (0, 0) to the bit, and
the same GP would suggest it again; with the separation the suggestion moves away and says so.
"""

from __future__ import annotations

import json
import time

import pytest

from bo_service.__main__ import main
from bo_service.config import load_study_config, settings_from_json
from bo_service.experiment import run_experiment
from bo_service.journal import StudyStore
from bo_service.migrate import migrate, next_index
from bo_service.optimiser import Observation, SuggestionSource, nearest_distance, plan_batch
from bo_service.runner import observations_before, run_study
from msgs.config import ConfigError
from tests.bo_service.cli_helpers import REPO, journal_records

PAPER_STUDY = REPO / "experiments" / "paper" / "study"
PAPER_EVALS = 13  # the evaluations flown before the separation existed (immutable history)


def _with(cfg, **acq):
    data = cfg.model_dump(mode="json")
    data["acquisition"] = {**data["acquisition"], **acq}
    return settings_from_json(data, "test")


def test_the_paper_studys_next_suggestion_moves_off_the_point_it_kept_re_flying():
    store = StudyStore(PAPER_STUDY)
    cfg = _with(store.settings(), min_separation=0.0, from_index=0)
    evals = {i: r for i, r in store.read().evals.items() if i < PAPER_EVALS}
    obs = observations_before(cfg, evals, PAPER_EVALS)
    observed = [o.params for o in obs]
    (free,) = plan_batch(cfg, PAPER_EVALS, obs)
    assert nearest_distance(cfg, free.params, observed) < 0.02  # back to a point it has flown
    assert free.moved_from is None

    sep = _with(cfg, min_separation=0.05, from_index=PAPER_EVALS)
    (moved,) = plan_batch(sep, PAPER_EVALS, obs)
    assert moved.source is SuggestionSource.UCB and moved.moved_from == free.params
    assert nearest_distance(cfg, moved.params, observed) >= 0.05
    assert all(0.0 <= v <= 1.0 for v in moved.params.values())
    assert moved.acq_gain <= free.acq_gain + 1e-9  # the gain of a new point, not of a re-flight
    assert moved.to_json()["moved_from"] == free.params
    assert plan_batch(sep, PAPER_EVALS, obs)[0].params == moved.params  # a pure function still

    later = _with(cfg, min_separation=0.05, from_index=PAPER_EVALS + 1)  # not yet in force at 13
    assert plan_batch(later, PAPER_EVALS, obs)[0].params == free.params


def test_a_far_suggestion_is_left_alone_and_an_impossible_separation_is_refused():
    cfg = load_study_config(None, {"objective": "synthetic", "acquisition.min_separation": 0.0})
    obs = [
        Observation({"scale": 0.1, "brightness": 0.1}, 0.2, 1e-4),
        Observation({"scale": 0.2, "brightness": 0.9}, 0.3, 1e-4),
    ]
    (free,) = plan_batch(cfg, 5, obs)
    assert nearest_distance(cfg, free.params, [o.params for o in obs]) > 0.05
    (same,) = plan_batch(_with(cfg, min_separation=0.05), 5, obs)
    assert same.params == free.params and same.moved_from is None
    crowded = [o for o in obs] + [Observation(free.params, 0.3, 1e-4)]
    with pytest.raises(ValueError, match="min_separation too large"):
        plan_batch(_with(cfg, min_separation=1.0, candidates=64), 5, crowded)


def test_migrating_a_study_is_recorded_and_only_its_new_suggestions_follow_it(tmp_path):
    root = tmp_path / "s"
    base = {"objective": "synthetic", "init_points": 3, "iterations": 2, "baseline": False,
            "gp.n_restarts": 1, "stop.acq_gain_eps": 0.0, "acquisition.min_separation": 0.0}  # fmt: skip
    run_study(root, None, base)
    store = StudyStore(root)
    before = store.read().ordered_evals()
    assert next_index(store.settings(), store) == 5

    with pytest.raises(ConfigError, match="'kappa' cannot be migrated"):
        migrate(root, {"kappa": 1.0}, "no")
    with pytest.raises(ConfigError, match="--reason is required"):
        migrate(root, {"acquisition.min_separation": 0.3}, " ")
    out = migrate(root, {"acquisition.min_separation": 0.3}, "deterministic objective")
    assert out.record.from_index == 5 and out.record.changes == {"acquisition.min_separation": [0.0, 0.3]}
    assert "git_commit" in out.record.code_version
    cfg = store.settings()
    assert (cfg.acquisition.min_separation, cfg.acquisition.from_index) == (0.3, 5)
    assert [m.reason for m in store.read().migrations] == ["deterministic objective"]
    from bo_service.analysis import status

    assert [m["from_index"] for m in status(store)["migrations"]] == [5]
    assert migrate(root, {"acquisition.min_separation": 0.3}, "again").record is None  # nothing changes
    with pytest.raises(ConfigError, match="fixed for this study.*can be migrated"):  # never silently
        run_study(root, None, {"acquisition.min_separation": 0.1})

    run_study(root, None, {"iterations": 5})
    evals = store.read().ordered_evals()
    assert [e.encode() for e in evals[:5]] == [e.encode() for e in before]  # history untouched
    for e in evals[5:]:
        earlier = [x.params for x in evals if x.index < e.index]
        assert nearest_distance(cfg, e.params, earlier) >= 0.3 - 1e-12
    assert any(e.suggestion.get("moved_from") for e in evals[5:])  # the rule had something to do


def test_migrating_an_experiment_moves_its_settings_and_study_together(tmp_path, capsys):
    out = tmp_path / "exp"
    over = {"objective": "synthetic", "init_points": 3, "iterations": 8, "validation_trials": 5,
            "synthetic.delay_s": 0.5, "analysis.grid_n": 9, "gp.n_restarts": 1, "stop.acq_gain_eps": 0.0,
            "acquisition.min_separation": 0.0, "max_wall_time_s": 4.0}  # fmt: skip
    t0 = time.monotonic()
    outcome = run_experiment(out, None, over)
    assert not outcome.finished and time.monotonic() - t0 < 60
    study = StudyStore(out / "study")
    n = len(study.read().evals)
    assert study.exists() and 0 < n < 11

    reason = ["--reason", "common random numbers: a re-evaluation repeats itself"]
    assert main(["migrate", "--out", str(out), "--set", "kappa=1", *reason]) == 2
    assert "--set" in capsys.readouterr().err
    assert (
        main(
            [
                "migrate",
                "--out",
                str(tmp_path / "nothing"),
                "--set",
                "acquisition.min_separation=0.2",
                *reason,
            ]
        )
        == 2
    )
    assert main(["migrate", "--out", str(out), "--set", "acquisition.min_separation=0.2", *reason]) == 0
    assert f"from evaluation {n} on" in capsys.readouterr().out
    settings = json.loads((out / "experiment.json").read_text())
    assert settings["acquisition"]["min_separation"] == 0.2 and settings["acquisition"]["from_index"] == n
    assert study.settings().acquisition.from_index == n
    (rec,) = journal_records(out, "migration")
    assert rec["from_index"] == n and rec["changes"] == {"acquisition.min_separation": [0.0, 0.2]}

    rest = {k: v for k, v in over.items() if k != "max_wall_time_s"}
    rest["iterations"] = 9
    with pytest.raises(ConfigError, match="iterations"):  # the experiment's settings stay frozen
        run_experiment(out, None, rest)
    assert run_experiment(out, None, {}).finished
    evals = study.read().ordered_evals()
    cfg = study.settings()
    for e in evals[n:]:
        assert nearest_distance(cfg, e.params, [x.params for x in evals if x.index < e.index]) >= 0.2 - 1e-12
    for page in ("results.md", "progress.md"):  # the reader is told where the rule changed, and why
        text = (out / page).read_text()
        assert f"- from evaluation {n}: `acquisition.min_separation` 0.0 -> 0.2" in text, page
        assert "common random numbers" in text and ("ucb (moved)" in text) == any(
            e.suggestion.get("moved_from") for e in evals
        ), page
    assert main(["migrate", "--out", str(out), "--set", "acquisition.min_separation=0.1", *reason]) == 2
    assert "finished" in capsys.readouterr().err


def test_the_repo_configs_separate_new_studies():
    from bo_service.experiment_config import load_experiment_config, study_config

    assert load_study_config().acquisition.min_separation > 0
    exp = load_experiment_config()
    assert study_config(exp).acquisition.min_separation == exp.acquisition.min_separation > 0
