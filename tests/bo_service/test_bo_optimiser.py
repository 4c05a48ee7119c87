"""GP-UCB behaviour: finds a known optimum, does not chase noise, plans batches, and stops by its rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bo_service.analysis import best_record
from bo_service.config import load_study_config
from bo_service.journal import StudyStore
from bo_service.objectives import wilson_interval
from bo_service.optimiser import Observation, SuggestionSource, derived_seed, fit_gp, plan_batch, predict
from bo_service.runner import StopReason, run_study
from tests.bo_service.cli_helpers import journal_records

OPT = {"scale": 0.77, "brightness": 0.66}


def _dist(p: dict) -> float:
    return math.hypot(p["scale"] - OPT["scale"], p["brightness"] - OPT["brightness"])


def test_noise_free_synthetic_optimum_found_within_tolerance(tmp_path):
    out = run_study(tmp_path / "s", None, {"objective": "synthetic", "iterations": 15, "baseline": False})
    # separated suggestions (configs/study.yaml) may converge before the budget: nothing new gains enough
    assert out.stop_reason in (StopReason.BUDGET, StopReason.ACQ_BELOW_EPS) and 10 <= out.evaluations <= 20
    evals = journal_records(tmp_path / "s", "eval")
    best = max(evals, key=lambda r: r["objective"])
    assert _dist(best["params"]) < 0.03
    assert best["objective"] > 0.9 - 0.005  # peak 0.9
    random_best = max(e["objective"] for e in evals[:5])
    assert random_best < best["objective"] - 0.1  # the GP, not the random start, found it


def test_noisy_synthetic_best_posterior_point_near_optimum(tmp_path):
    over = {"objective": "synthetic", "iterations": 25, "trials": 10, "synthetic.noise": "binomial"}
    run_study(tmp_path / "s", None, {**over, "baseline": False})
    study = StudyStore(tmp_path / "s")
    best = best_record(study.settings(), study.read())
    assert _dist(best["params"]) < 0.12
    assert 0.75 < best["posterior_mean"] < 1.05


def test_gp_noise_term_smooths_binomial_noise():
    """A flat true rate of 0.5 seen through 10-trial campaigns: the posterior must not chase the noise."""
    cfg = load_study_config(None, {"objective": "synthetic", "synthetic.noise": "binomial"})
    rng = np.random.default_rng(7)
    xs = rng.uniform(size=(14, 2))
    ks = rng.binomial(10, 0.5, size=14)
    var = [((k + 1) / 12) * (1 - (k + 1) / 12) / 10 for k in ks]
    noisy = [
        Observation({"scale": a, "brightness": b}, k / 10, v)
        for (a, b), k, v in zip(xs, ks, var, strict=True)
    ]
    exact = [Observation(o.params, o.value, 1e-8) for o in noisy]
    spread_obs = np.std([o.value for o in noisy])
    m_noisy, _ = predict(fit_gp(cfg, noisy, 1), [o.params for o in noisy])
    m_exact, _ = predict(fit_gp(cfg, exact, 1), [o.params for o in noisy])
    assert np.std(m_noisy) < 0.5 * spread_obs
    assert abs(np.mean(m_noisy) - 0.5) < 0.1
    assert np.std(m_exact) > 0.9 * spread_obs  # without the noise term it interpolates every campaign


def test_batch_plan_is_pure_and_spreads_its_points():
    cfg = load_study_config(None, {"objective": "synthetic", "workers": 3, "init_points": 4})
    init = plan_batch(cfg, 0, [])
    assert [s.index for s in init] == [0, 1, 2] and all(s.source is SuggestionSource.RANDOM for s in init)
    obs = [Observation(s.params, 0.1 + 0.1 * s.index, 1e-3) for s in init + plan_batch(cfg, 3, [])]
    a = plan_batch(cfg, 4, obs)
    b = plan_batch(cfg, 4, obs)
    assert [s.params for s in a] == [s.params for s in b]
    assert [s.index for s in a] == [4, 5, 6]
    pts = np.array([[s.params["scale"], s.params["brightness"]] for s in a])
    gaps = [np.linalg.norm(pts[i] - pts[j]) for i in range(3) for j in range(i + 1, 3)]
    assert min(gaps) > 0.02
    assert all(s.acq_gain is not None and s.acq_max >= s.acq_gain for s in a)
    assert derived_seed(0, 4) != derived_seed(0, 5)


@pytest.mark.parametrize(
    ("over", "reason", "count"),
    [
        ({"stop.success_threshold": 0.85}, StopReason.SUCCESS_THRESHOLD, None),
        ({"stop.acq_gain_eps": 1.0}, StopReason.ACQ_BELOW_EPS, 5),
        ({"iterations": 3}, StopReason.BUDGET, 8),
        ({"max_wall_time_s": 0.5, "synthetic.delay_s": 0.3}, StopReason.WALL_TIME, None),
    ],
)
def test_stopping_rules_fire(tmp_path, over, reason, count):
    base = {"objective": "synthetic", "iterations": 20, "baseline": False, "stop.acq_gain_eps": 0.0}
    out = run_study(tmp_path / "s", None, {**base, **over})
    assert out.stop_reason is reason
    evals = journal_records(tmp_path / "s", "eval")
    if count is not None:
        assert len(evals) == count
    else:
        assert len(evals) < 25
    if reason is StopReason.SUCCESS_THRESHOLD:
        assert max(e["objective"] for e in evals) >= 0.85
    stops = journal_records(tmp_path / "s", "stop")
    assert stops[-1]["reason"] == reason.value and stops[-1]["evaluations"] == len(evals)


def test_success_threshold_waits_for_the_initial_design(tmp_path):
    """The paper tests the threshold inside the GP loop: a random initial point that reaches it does not
    stop the study; the first GP-UCB evaluation that reaches it does."""
    over = {"objective": "synthetic", "iterations": 20, "baseline": False, "stop.acq_gain_eps": 0.0}
    out = run_study(tmp_path / "s", None, {**over, "stop.success_threshold": 0.0})
    assert out.stop_reason is StopReason.SUCCESS_THRESHOLD
    evals = journal_records(tmp_path / "s", "eval")
    assert [e["index"] for e in evals] == list(range(6))  # 5 initial points, then one GP suggestion


def test_wilson_interval_matches_the_textbook():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    with pytest.raises(ValueError, match="trials"):
        wilson_interval(1, 0)


def test_one_wilson_interval_for_the_service_and_the_campaigns():
    from scipy.stats import binomtest

    from groundstation.campaign.scoring import wilson_interval as campaign_wilson

    for k, n in ((0, 10), (3, 10), (7, 7), (1, 2)):
        ci = binomtest(k, n).proportion_ci(method="wilson")
        assert wilson_interval(k, n) == campaign_wilson(k, n) == (ci.low, ci.high)
