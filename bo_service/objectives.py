"""Objective values from per-condition results: aggregation, noise model, Wilson intervals, synthetic bump.

A job's result is a mapping condition -> ``ConditionResult`` (successes out of trials). The objective
is their mean or their worst case (``Aggregate``); its noise variance comes from a binomial model with
a Laplace-smoothed rate (k+1)/(n+2), so an all-success or all-failure campaign still counts as noisy.
The synthetic objective is a Gaussian bump of known optimum, for testing the service without training.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from bo_service.config import Aggregate, ObjectiveKind, StudyConfig, SyntheticNoise
from bo_service.journal import BaselineRecord, EvalRecord
from bo_service.optimiser import Observation
from groundstation.campaign.scoring import wilson_interval as campaign_wilson


@dataclass(frozen=True)
class ConditionResult:
    """The outcome of one campaign: ``successes`` of ``trials`` (float only for the noise-free synthetic)."""

    successes: float
    trials: int
    per_trial: list[dict[str, Any]] = field(default_factory=list)  # scalar fields of each trial
    report: str | None = None
    wall_time_s: float = 0.0
    sim_time_s: float | None = None
    reused: bool = False

    @property
    def success_rate(self) -> float:
        return self.successes / self.trials

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out["success_rate"] = self.success_rate
        out["ci95"] = list(wilson_interval(self.successes, self.trials))
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ConditionResult:
        fields = {k: data[k] for k in cls.__dataclass_fields__ if k in data}
        return cls(**fields)


def wilson_interval(successes: float, trials: int) -> tuple[float, float]:
    """The campaigns' Wilson 95% interval; a fractional (synthetic, noise-free) count is rounded."""
    if trials <= 0:
        raise ValueError(f"trials must be positive, got {trials}")
    return campaign_wilson(round(successes), trials)


def binomial_var(result: ConditionResult) -> float:
    """Variance of the observed success rate under a binomial model, Laplace-smoothed."""
    p = (result.successes + 1.0) / (result.trials + 2.0)
    return p * (1.0 - p) / result.trials


def _noise_free(cfg: StudyConfig) -> bool:
    return cfg.objective is ObjectiveKind.SYNTHETIC and cfg.synthetic.noise is SyntheticNoise.NONE


def aggregate(cfg: StudyConfig, results: Mapping[str, ConditionResult]) -> float:
    rates = [results[c].success_rate for c in cfg.conditions]
    return float(np.mean(rates)) if cfg.aggregate is Aggregate.MEAN else float(np.min(rates))


def observation_noise_var(cfg: StudyConfig, results: Mapping[str, ConditionResult]) -> float:
    """Noise variance of the aggregated objective; the floor stands in for a noise-free synthetic run."""
    if _noise_free(cfg):
        return cfg.gp.noise_var_min
    variances = [binomial_var(results[c]) for c in cfg.conditions]
    if cfg.aggregate is Aggregate.MEAN:
        var = float(np.sum(variances)) / len(variances) ** 2
    else:
        worst = min(cfg.conditions, key=lambda c: results[c].success_rate)
        var = binomial_var(results[worst])
    return max(var, cfg.gp.noise_var_min)


def results_from_record(record: EvalRecord | BaselineRecord) -> dict[str, ConditionResult]:
    return {c: ConditionResult.from_json(r) for c, r in record.conditions.items()}


def observation_from_record(cfg: StudyConfig, record: EvalRecord) -> Observation:
    results = results_from_record(record)
    return Observation(
        params={k: float(v) for k, v in record.params.items()},
        value=aggregate(cfg, results),
        noise_var=observation_noise_var(cfg, results),
    )


def condition_observation(cfg: StudyConfig, record: EvalRecord, condition: str) -> Observation:
    """One condition's success rate at a record's point, for the per-condition posterior plots."""
    result = results_from_record(record)[condition]
    noise = cfg.gp.noise_var_min if _noise_free(cfg) else max(binomial_var(result), cfg.gp.noise_var_min)
    return Observation({k: float(v) for k, v in record.params.items()}, result.success_rate, noise)


def synthetic_rate(cfg: StudyConfig, params: Mapping[str, float], condition: str) -> float:
    """The true success rate of the synthetic bump at ``params`` under ``condition``."""
    syn = cfg.synthetic
    d2 = sum((float(params[k]) - syn.optimum[k]) ** 2 for k in cfg.bounds)
    peak = syn.peak.get(condition, 0.8)
    return syn.floor + (peak - syn.floor) * math.exp(-d2 / (2.0 * syn.width**2))


def synthetic_job(cfg: StudyConfig, params: Mapping[str, float], job_key: int) -> dict[str, ConditionResult]:
    """Evaluate the synthetic objective; with binomial noise each trial is a seeded Bernoulli draw.

    ``job_key`` is 0 for the baseline and index + 1 for evaluations, so every job has its own stream.
    """
    t0 = time.perf_counter()
    if cfg.synthetic.delay_s:
        time.sleep(cfg.synthetic.delay_s)
    out: dict[str, ConditionResult] = {}
    for ci, condition in enumerate(cfg.conditions):
        rate = synthetic_rate(cfg, params, condition)
        if cfg.synthetic.noise is SyntheticNoise.BINOMIAL:
            rng = np.random.default_rng([cfg.seed, job_key, ci])
            wins = rng.random(cfg.trials) < rate
            per_trial = [{"trial": i, "success": bool(w)} for i, w in enumerate(wins)]
            successes: float = float(np.sum(wins))
        else:
            per_trial, successes = [], rate * cfg.trials
        out[condition] = ConditionResult(
            successes, cfg.trials, per_trial, wall_time_s=time.perf_counter() - t0
        )
    return out
