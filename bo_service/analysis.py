"""What a study found: status, best point, per-condition posterior contours, robust region, Wilson table.

The posterior is refitted here from the journal (seeded from the study seed), one GP per condition on
that condition's success rates, plus one on the aggregated objective. "Best" is the evaluated point
with the highest posterior mean of the objective, not the highest raw score: with 10 noisy trials a
single lucky campaign should not win. Contours are drawn over the first two decision variables; any
further ones are held at the best point's values.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from bo_service.config import StudyConfig
from bo_service.journal import BaselineRecord, EvalRecord, JournalContents, StudyStore
from bo_service.objectives import (
    condition_observation,
    observation_from_record,
    results_from_record,
    wilson_interval,
)
from bo_service.optimiser import derived_seed, fit_gp, predict

log = logging.getLogger(__name__)

ANALYSIS_SEED_KEY = 2**31 - 1  # keeps the analysis GP fits apart from every suggestion's stream


def best_record(cfg: StudyConfig, contents: JournalContents) -> dict[str, Any] | None:
    """The evaluation with the highest posterior mean objective (ties: lowest index)."""
    records = contents.ordered_evals()
    if not records:
        return None
    obs = [observation_from_record(cfg, r) for r in records]
    opt = fit_gp(cfg, obs, derived_seed(cfg.seed, ANALYSIS_SEED_KEY))
    mean, std = predict(opt, [o.params for o in obs])
    i = int(np.argmax(mean))
    return {**records[i].encode(), "posterior_mean": float(mean[i]), "posterior_std": float(std[i])}


def _condition_rows(record: EvalRecord | BaselineRecord | None) -> dict[str, dict[str, Any]]:
    if record is None:
        return {}
    rows = {}
    for c, r in results_from_record(record).items():
        lo, hi = wilson_interval(r.successes, r.trials)
        rows[c] = {
            "successes": r.successes,
            "trials": r.trials,
            "success_rate": r.success_rate,
            "ci95": [lo, hi],
        }
    return rows


def status(study: StudyStore) -> dict[str, Any]:
    """Everything ``status --json`` prints: counts, best, baseline, stops, journal problems."""
    cfg = study.settings()
    contents = study.read()
    best = best_record(cfg, contents)
    raw_best = max(contents.evals.values(), key=lambda r: observation_from_record(cfg, r).value, default=None)
    return {
        "study": str(study.root),
        "objective": cfg.objective.value,
        "conditions": list(cfg.conditions),
        "aggregate": cfg.aggregate.value,
        "observations": len(contents.evals),
        "budget": cfg.budget,
        "in_flight_or_lost": contents.in_flight,
        "best": None
        if best is None
        else {
            "index": best["index"],
            "params": best["params"],
            "objective": best["objective"],
            "posterior_mean": best["posterior_mean"],
            "posterior_std": best["posterior_std"],
            "model": best["model"],
            "conditions": _condition_rows(contents.evals[best["index"]]),
        },
        "best_observed": None
        if raw_best is None
        else {
            "index": raw_best.index,
            "params": raw_best.params,
            "objective": raw_best.objective,
        },
        "baseline": None
        if contents.baseline is None
        else {
            "objective": contents.baseline.objective,
            "conditions": _condition_rows(contents.baseline),
        },
        "stops": [s.encode() for s in contents.stops],
        "migrations": [m.encode() for m in contents.migrations],
        "skipped_lines": [{"line": n, "reason": why} for n, why in contents.bad_lines],
        "duplicates_ignored": contents.duplicates,
        "job_time_s_mean": _mean([r.timings["job_s"] for r in contents.evals.values()]),
        "suggest_time_s_mean": _mean(
            [r.suggestion["suggest_s"] for r in contents.evals.values() if r.suggestion["source"] == "ucb"]
        ),
    }


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def posterior_grid(cfg: StudyConfig, contents: JournalContents, hold: dict[str, float]) -> dict[str, Any]:
    """Posterior mean per condition on a grid over the first two variables (others at ``hold``)."""
    names = list(cfg.bounds)
    if len(names) < 2:
        raise ValueError("contour plots need at least two decision variables")
    (xn, yn), n = names[:2], cfg.analysis.grid_n
    xs = np.linspace(*cfg.bounds[xn], n)
    ys = np.linspace(*cfg.bounds[yn], n)
    gx, gy = np.meshgrid(xs, ys)
    points = [{**hold, xn: float(a), yn: float(b)} for a, b in zip(gx.ravel(), gy.ravel(), strict=True)]
    records = contents.ordered_evals()
    means = {}
    for c in cfg.conditions:
        obs = [condition_observation(cfg, r, c) for r in records]
        opt = fit_gp(cfg, obs, derived_seed(cfg.seed, ANALYSIS_SEED_KEY))
        means[c] = predict(opt, points)[0].reshape(gx.shape)
    return {"x_name": xn, "y_name": yn, "x": xs, "y": ys, "gx": gx, "gy": gy, "mean": means}


def robust_region(cfg: StudyConfig, grid: dict[str, Any]) -> dict[str, Any]:
    """Where every condition's posterior mean exceeds the threshold, and the point there with the best
    worst-condition mean."""
    stack = np.stack([grid["mean"][c] for c in cfg.conditions])
    worst = stack.min(axis=0)
    mask = worst > cfg.analysis.region_threshold
    out: dict[str, Any] = {
        "threshold": cfg.analysis.region_threshold,
        "fraction": float(mask.mean()),
        "best": None,
    }
    if mask.any():
        flat = np.where(mask.ravel(), worst.ravel(), -np.inf)
        k = int(np.argmax(flat))
        out["best"] = {
            grid["x_name"]: float(grid["gx"].ravel()[k]),
            grid["y_name"]: float(grid["gy"].ravel()[k]),
            "worst_condition_mean": float(worst.ravel()[k]),
            "condition_means": {c: float(grid["mean"][c].ravel()[k]) for c in cfg.conditions},
        }
    out["mask"] = mask
    return out


def comparison_table(cfg: StudyConfig, contents: JournalContents) -> list[dict[str, Any]]:
    """Baseline vs best, per condition: k/n, rate and 95% Wilson interval."""
    best = best_record(cfg, contents)
    best_rows = _condition_rows(None if best is None else contents.evals[best["index"]])
    base = _condition_rows(contents.baseline)
    return [{"condition": c, "baseline": base.get(c), "best": best_rows.get(c)} for c in cfg.conditions]


def format_table(rows: list[dict[str, Any]]) -> str:
    def cell(r: dict[str, Any] | None) -> str:
        if r is None:
            return "-"
        lo, hi = r["ci95"]
        k = r["successes"]
        k_text = f"{k:.0f}" if float(k).is_integer() else f"{k:.2f}"
        return f"{r['success_rate']:.0%} ({k_text}/{r['trials']}, 95% CI {lo:.0%}-{hi:.0%})"

    lines = ["| condition | baseline | best |", "|---|---|---|"]
    lines += [f"| {r['condition']} | {cell(r['baseline'])} | {cell(r['best'])} |" for r in rows]
    return "\n".join(lines)
