"""The experiment's report: results.json (the issue's schema), analysis.json, results.md and plots.

Everything is rebuilt from the files of the experiment directory (its journal, the study's journal,
the campaign and train reports), so rerunning the report phase gives the same numbers. Statistics:
Wilson 95% intervals are the campaigns' own (``groundstation.campaign.scoring.wilson_interval``); the
before/after test is an exact McNemar test on the paired trials (trial i of the baseline and of the
validation share the start and the simulator seed): under H0 the discordant pairs split 50/50, so
p = ``scipy.stats.binomtest(b, b + c, 0.5)``, two-sided, and 1 when there is no discordant pair.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import binomtest

from bo_service.config import ObjectiveKind, StudyConfig
from bo_service.experiment import RESULTS_FILE, Experiment, Phase, read_json
from bo_service.experiment_config import ExperimentConfig
from bo_service.journal import JournalContents, write_json_atomic
from groundstation.campaign.scoring import wilson_interval

log = logging.getLogger(__name__)

# The paper's figures (10 trials each; None where it reports none) and this project's targets (issue 15).
PAPER_SUCCESS = {"day": (0.5, 0.7), "night": (None, 0.7), "night_rain": (None, 0.5)}
PAPER_CONFIDENCE = {"day": (0.3, 0.5), "night": (0.0, 0.5), "night_rain": (None, None)}
PAPER_SHARED_PARAMS = {"scale": 0.77, "brightness": 0.66}
TARGET_SUCCESS = {"day": 0.95, "night": 0.90, "night_rain": 0.85}
TARGET_CONFIDENCE = {"day": 0.80, "night": 0.80}
PROBE_STAT = "mean"  # the probe's reported confidence: mean over its window (no detection counts 0)


def mcnemar_exact(before: list[bool], after: list[bool]) -> dict[str, Any]:
    """Exact McNemar test of paired outcomes: b = success -> failure, c = failure -> success."""
    if len(before) != len(after):
        raise ValueError(f"paired outcomes need equal lengths, got {len(before)} and {len(after)}")
    b = sum(1 for x, y in zip(before, after, strict=True) if x and not y)
    c = sum(1 for x, y in zip(before, after, strict=True) if y and not x)
    p = float(binomtest(b, b + c, 0.5).pvalue) if b + c else 1.0
    return {"b": b, "c": c, "p": p}


def side(result: dict[str, Any]) -> dict[str, Any]:
    k, n = round(float(result["successes"])), int(result["trials"])
    return {"successes": k, "trials": n, "ci95": list(wilson_interval(k, n))}


def paired(base: dict[str, Any], after: dict[str, Any]) -> tuple[list[bool], list[bool]]:
    """Trial-by-trial outcomes, checked to be the same trials (index and, when recorded, sim seed)."""
    rows_b = sorted(base["result"]["per_trial"], key=_trial_index)
    rows_a = sorted(after["result"]["per_trial"], key=_trial_index)
    if len(rows_b) != len(rows_a):
        raise ValueError(
            f"{base['condition']}: {len(rows_b)} baseline trials but {len(rows_a)} validation trials"
        )
    for rb, ra in zip(rows_b, rows_a, strict=True):
        if _trial_index(rb) != _trial_index(ra) or rb.get("sim_seed") != ra.get("sim_seed"):
            raise ValueError(
                f"{base['condition']}: trial {_trial_index(rb)} is not paired (start or seed differ)"
            )
    return [bool(r["success"]) for r in rows_b], [bool(r["success"]) for r in rows_a]


def _trial_index(row: dict[str, Any]) -> int:
    return int(row.get("index", row.get("trial", 0)))


def _probe_value(rec: dict[str, Any]) -> float | None:
    probe = rec.get("probe")
    return None if not probe else float(probe[PROBE_STAT])


SEARCH_BAND_M = 3.0  # a timeout that ends this close to the search height was still searching


def failure_kinds(exp: Experiment, rec: dict[str, Any]) -> dict[str, Any]:
    """Where one campaign's failed trials ended, from its report and the companion's stats beside it:
    ``held_at_search_height`` (timed out within SEARCH_BAND_M of ``mission.search_height_m``: nothing was
    tracked down from there, wherever it was over the town), ``timeout_elsewhere`` (timed out on the way down or up),
    ``landed_off_pad`` (touched down outside the success radius) and any other outcome by name; and
    ``search_frame_share``, the companion's frames spent in the search (nothing tracked) over all."""
    import yaml

    if not rec["result"].get("report"):  # a synthetic campaign: its journal rows are all there is
        report_path, report = exp.root / "-", {"trials": rec["result"].get("per_trial") or []}
    else:
        report_path = exp.root / rec["result"]["report"]
        report = read_json(report_path)
    out_dir = report_path.with_suffix("")
    search_h = None
    for cfg_path in sorted(out_dir.glob("configs/worker*_companion.yaml")):
        search_h = float(
            (yaml.safe_load(cfg_path.read_text()) or {}).get("mission", {}).get("search_height_m")
        )
        break
    kinds: dict[str, int] = {}
    for t in report.get("trials") or []:
        if not isinstance(t, dict):
            t = {"success": bool(t), "outcome": "unrecorded"}
        if t.get("success"):
            continue
        outcome = str(t.get("outcome") or "unrecorded")
        if outcome == "timeout":
            height = -float(t["final_pos_ned_m"][2]) if t.get("final_pos_ned_m") else None
            searching = (
                search_h is not None and height is not None and abs(height - search_h) <= SEARCH_BAND_M
            )
            kind = "held_at_search_height" if searching else "timeout_elsewhere"
        elif outcome == "landed":
            kind = "landed_off_pad"
        else:
            kind = outcome
        kinds[kind] = kinds.get(kind, 0) + 1
    frames = searching_frames = 0
    for stats_path in sorted(out_dir.glob("logs/worker*_companion_stats.json")):
        st = read_json(stats_path)
        frames += int(st.get("frames") or 0)
        searching_frames += int(st.get("search_frames") or 0)
    return {
        "failed": sum(kinds.values()),
        "kinds": kinds,
        "search_height_m": search_h,
        "search_frame_share": searching_frames / frames if frames else None,
    }


def results_json(exp: Experiment, cfg: ExperimentConfig) -> dict[str, Any]:
    """The issue's schema, exactly."""
    study = exp.records("study")[0]
    conditions, probe = {}, {}
    for c in cfg.conditions:
        base, after = exp.campaign(Phase.BASELINE, c), exp.campaign(Phase.VALIDATION, c)
        if after["model_sha256"] is not None and after["model_sha256"] != study["best_model_sha256"]:
            raise ValueError(
                f"validation {c}: flew model {after['model_sha256']}, not the best {study['best_model_sha256']}"
            )
        test = mcnemar_exact(*paired(base, after))
        conditions[c] = {
            "baseline": side(base["result"]),
            "after_bo": side(after["result"]),
            "mcnemar_p": test["p"],
        }
        probe[c] = {"baseline": _probe_value(base), "after_bo": _probe_value(after)}
    return {
        "conditions": conditions,
        "confidence_probe": probe,
        "best_params": study["best_params"],
        "best_evaluation": study["best_evaluation"],
        "best_model_sha256": study["best_model_sha256"],
        "study_seed": cfg.study_seed,
        "validation_seed": cfg.validation_seed,
        "evaluations": study["evaluations"],
        "stopped": study["stopped"],
    }


def posterior(scfg: StudyConfig, contents: JournalContents, hold: dict[str, float]) -> dict[str, Any]:
    """Per-condition GP posterior mean and std on the analysis grid (the same fits as ``analysis``)."""
    from bo_service.analysis import ANALYSIS_SEED_KEY
    from bo_service.objectives import condition_observation
    from bo_service.optimiser import derived_seed, fit_gp, predict

    xn, yn = list(scfg.bounds)[:2]
    xs, ys = (
        np.linspace(*scfg.bounds[xn], scfg.analysis.grid_n),
        np.linspace(*scfg.bounds[yn], scfg.analysis.grid_n),
    )
    gx, gy = np.meshgrid(xs, ys)
    points = [{**hold, xn: float(a), yn: float(b)} for a, b in zip(gx.ravel(), gy.ravel(), strict=True)]
    records = contents.ordered_evals()
    mean, std = {}, {}
    for c in scfg.conditions:
        opt = fit_gp(
            scfg,
            [condition_observation(scfg, r, c) for r in records],
            derived_seed(scfg.seed, ANALYSIS_SEED_KEY),
        )
        m, s = predict(opt, points)
        mean[c], std[c] = m.reshape(gx.shape), s.reshape(gx.shape)
    return {"x_name": xn, "y_name": yn, "x": xs, "y": ys, "gx": gx, "gy": gy, "mean": mean, "std": std}


def _grid_argmax(grid: dict[str, Any], values: np.ndarray) -> dict[str, float]:
    k = int(np.argmax(values.ravel()))
    return {grid["x_name"]: float(grid["gx"].ravel()[k]), grid["y_name"]: float(grid["gy"].ravel()[k])}


def study_analysis(cfg: ExperimentConfig, exp: Experiment) -> dict[str, Any]:
    """Day-only optimum and shared region from the per-condition posteriors, the trace, wall times."""
    from bo_service.analysis import robust_region

    study = exp.study
    scfg, contents = study.settings(), study.read()
    best = exp.records("study")[0]
    out: dict[str, Any] = {"trace": evaluation_trace(scfg, contents), "day_only": None, "shared_region": None}
    if len(contents.evals) >= 2:
        grid = posterior(scfg, contents, {k: float(v) for k, v in best["best_params"].items()})
        day = cfg.day_condition
        day_best = max(contents.ordered_evals(), key=lambda r: _nearest_mean(grid, day, r.params))
        out["day_only"] = {
            "condition": day,
            "grid_optimum": _grid_argmax(grid, grid["mean"][day]),
            "grid_optimum_posterior_mean": float(grid["mean"][day].max()),
            "best_evaluation": day_best.index,
            "best_evaluation_params": day_best.params,
        }
        region = robust_region(scfg, grid)
        out["shared_region"] = {k: v for k, v in region.items() if k != "mask"}
        out["_grid"] = grid
    return out


def _nearest_mean(grid: dict[str, Any], condition: str, params: dict[str, float]) -> float:
    i = int(np.argmin(np.abs(grid["y"] - params[grid["y_name"]])))
    j = int(np.argmin(np.abs(grid["x"] - params[grid["x_name"]])))
    return float(grid["mean"][condition][i, j])


def evaluation_trace(scfg: StudyConfig, contents: JournalContents) -> list[dict[str, Any]]:
    """One row per journaled evaluation, in index order: source, params, objective, acquisition gain, conditions."""
    rows = []
    for r in contents.ordered_evals():
        sug = r.suggestion or {}
        rows.append({
            "index": r.index, "source": sug.get("source"), "params": r.params, "objective": r.objective,
            "acq_gain": sug.get("acq_gain"), "moved_from": sug.get("moved_from"),
            "conditions": {c: side(v) for c, v in r.conditions.items()},
        })  # fmt: skip
    return rows


def wall_times(exp: Experiment, cfg: ExperimentConfig) -> dict[str, float]:
    """Wall time per phase from the reports (campaign reports count resumed pieces; lost jobs are not counted)."""
    out = {p.value: sum(r["wall_s"] for r in exp.records("campaign") if r["phase"] == p.value)
           for p in (Phase.BASELINE, Phase.VALIDATION)}  # fmt: skip
    study = exp.study
    total = 0.0
    for r in study.read().ordered_evals():
        if cfg.objective is ObjectiveKind.SYNTHETIC:
            total += float(r.timings.get("job_s", 0.0))
            continue
        total += float(read_json(study.job_dir(r.index) / "train.json").get("wall_time_s", 0.0))
        for res in r.conditions.values():
            rep = read_json(Path(res["report"])) if res.get("report") else {}
            total += float(rep.get("wall_time_s", res.get("wall_time_s", 0.0)))
    out[Phase.STUDY.value] = total
    return out


def write_results(exp: Experiment, cfg: ExperimentConfig) -> list[str]:
    """Write results.json, analysis.json, results.md and the plots; returns the paths (relative)."""
    from bo_service.experiment_markdown import render_markdown
    from bo_service.experiment_plots import draw

    results = results_json(exp, cfg)
    analysis = study_analysis(cfg, exp)
    grid = analysis.pop("_grid", None)
    analysis["wall_time_s"] = wall_times(exp, cfg)
    analysis["migrations"] = exp.records("migration")
    analysis["mcnemar"] = {}
    for c in cfg.conditions:
        analysis["mcnemar"][c] = mcnemar_exact(
            *paired(exp.campaign(Phase.BASELINE, c), exp.campaign(Phase.VALIDATION, c))
        )
    analysis["probe"] = {c: {p.value: exp.campaign(p, c)["probe"] for p in (Phase.BASELINE, Phase.VALIDATION)}
                         for c in cfg.conditions}  # fmt: skip
    analysis["outcomes"] = {c: {p.value: exp.campaign(p, c)["outcomes"] for p in (Phase.BASELINE, Phase.VALIDATION)}
                            for c in cfg.conditions}  # fmt: skip
    analysis["failures"] = {c: {p.value: failure_kinds(exp, exp.campaign(p, c)) for p in (Phase.BASELINE, Phase.VALIDATION)}
                            for c in cfg.conditions}  # fmt: skip
    figures = draw(exp, grid) if grid is not None else []
    analysis["figures"] = figures
    write_json_atomic(exp.root / RESULTS_FILE, results)
    write_json_atomic(exp.root / "analysis.json", analysis)
    (exp.root / "results.md").write_text(render_markdown(cfg, exp.records("study")[0], results, analysis))
    log.info("report written to %s", exp.root)
    return [RESULTS_FILE, "analysis.json", "results.md", *figures]
