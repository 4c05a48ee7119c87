"""results.md: the paper's table beside ours, confidence, targets, study figures, trace, wall time."""

from __future__ import annotations

from typing import Any

from bo_service.experiment_config import ExperimentConfig
from bo_service.experiment_report import (
    PAPER_CONFIDENCE,
    PAPER_SHARED_PARAMS,
    PAPER_SUCCESS,
    PROBE_STAT,
    TARGET_CONFIDENCE,
    TARGET_SUCCESS,
)


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:.0%}"


def _side(s: dict[str, Any]) -> str:
    lo, hi = s["ci95"]
    return f"{s['successes'] / s['trials']:.0%} ({s['successes']}/{s['trials']}, 95% CI {lo:.0%}-{hi:.0%})"


def _minimums(cfg: ExperimentConfig) -> list[str]:
    """The issue's minimum counts: 50 validation trials per condition, 10 per study evaluation."""
    if cfg.validation_trials >= 50 and cfg.study_trials >= 10:
        return []
    return [
        f"**Below the protocol's counts** ({cfg.validation_trials} validation trials per condition, "
        f"{cfg.study_trials} per study evaluation; the protocol asks for >= 50 and 10): not the paper's experiment.",
        "",
    ]


def _duration(s: float) -> str:
    return f"{s:.1f} s" if s < 60 else f"{s / 60:.1f} min"


def _params(p: dict[str, float] | None) -> str:
    return "-" if not p else ", ".join(f"{k} {v:.3f}" for k, v in p.items())


def _met(value: float | None, target: float | None) -> str:
    if target is None:
        return "-"
    if value is None:
        return f">= {target:.0%}: no value"
    return f">= {target:.0%}: {'met' if value >= target else 'MISSED'}"


def _success_table(cfg: ExperimentConfig, results: dict[str, Any], analysis: dict[str, Any]) -> list[str]:
    lines = [
        "| condition | paper: baseline -> after BO (10 trials) | ours: baseline | ours: after BO | McNemar exact p (b, c) | target |",
        "|---|---|---|---|---|---|",
    ]
    for c in cfg.conditions:
        r, m = results["conditions"][c], analysis["mcnemar"][c]
        pb, pa = PAPER_SUCCESS.get(c, (None, None))
        after = r["after_bo"]["successes"] / r["after_bo"]["trials"]
        lines.append(
            f"| {c} | {_pct(pb)} -> {_pct(pa)} | {_side(r['baseline'])} | {_side(r['after_bo'])} | "
            f"{r['mcnemar_p']:.3g} ({m['b']}, {m['c']}) | {_met(after, TARGET_SUCCESS.get(c))} |"
        )
    return lines


def _confidence_table(cfg: ExperimentConfig, analysis: dict[str, Any]) -> list[str]:
    lines = [
        f"| condition | paper: baseline -> after BO | ours: baseline ({PROBE_STAT}, max) | ours: after BO ({PROBE_STAT}, max) | target |",
        "|---|---|---|---|---|",
    ]
    for c in cfg.conditions:
        pb, pa = PAPER_CONFIDENCE.get(c, (None, None))
        cells = []
        for phase in ("baseline", "validation"):
            p = analysis["probe"][c][phase]
            cells.append("-" if not p else f"{p[PROBE_STAT]:.0%}, {p['max']:.0%} ({p['n_status']} statuses)")
        after = analysis["probe"][c]["validation"]
        value = None if not after else after[PROBE_STAT]
        lines.append(
            f"| {c} | {_pct(pb)} -> {_pct(pa)} | {cells[0]} | {cells[1]} | {_met(value, TARGET_CONFIDENCE.get(c))} |"
        )
    return lines


def _outcome_table(cfg: ExperimentConfig, analysis: dict[str, Any]) -> list[str]:
    lines = ["| condition | baseline outcomes | after BO outcomes |", "|---|---|---|"]
    for c in cfg.conditions:
        cells = [", ".join(f"{k} {v}" for k, v in (analysis["outcomes"][c][p] or {}).items()) or "-"
                 for p in ("baseline", "validation")]  # fmt: skip
        lines.append(f"| {c} | {cells[0]} | {cells[1]} |")
    return lines


KIND_TEXT = {
    "held_at_search_height": "timed out holding at the {h:.0f} m search height (nothing tracked down from there)",
    "timeout_elsewhere": "timed out away from the search height (on the way down or up)",
    "landed_off_pad": "touched down outside the success radius",
}


def _failure_text(f: dict[str, Any]) -> str:
    h = f.get("search_height_m") or 0.0
    parts = [
        f"{n} {KIND_TEXT.get(k, 'ended as ' + k).format(h=h)}"
        for k, n in sorted(f["kinds"].items(), key=lambda kv: -kv[1])
    ]
    share = f.get("search_frame_share")
    return "; ".join(parts) + (
        "" if share is None else f"; the companion spent {share:.1%} of its frames searching"
    )


def _failing_part(f: dict[str, Any]) -> str:
    """The part of the loop that fails, read off where most failed trials ended."""
    kinds, failed = f["kinds"], f["failed"]
    if kinds.get("held_at_search_height", 0) * 2 >= failed:
        return "detection: the pad is not found from the search height"
    if kinds.get("landed_off_pad", 0) * 2 >= failed:
        return "the final approach: touchdowns off the pad (control, or a false detection followed down)"
    if kinds.get("timeout_elsewhere", 0) * 2 >= failed:
        return (
            "the descent: trials run out of time between the search height and the ground (tracking or speed)"
        )
    return "no single part (the outcomes table above has them all)"


def _miss_lines(cfg: ExperimentConfig, results: dict[str, Any], analysis: dict[str, Any]) -> list[str]:
    """For every missed target: the figures, and the part that fails (issue 15, targets)."""
    out = []
    for c in cfg.conditions:
        after = results["conditions"][c]["after_bo"]
        rate, target = after["successes"] / after["trials"], TARGET_SUCCESS.get(c)
        if target is not None and rate < target:
            f = analysis.get("failures", {}).get(c, {}).get("validation")
            why = (
                ""
                if not f or not f["failed"]
                else f": {f['failed']} failed ({_failure_text(f)}). The part that fails: {_failing_part(f)}"
            )
            out.append(
                f"- **{c}, landing {rate:.0%} ({after['successes']}/{after['trials']}) against >= {target:.0%}**{why}."
            )
        probe, ptarget = analysis["probe"][c]["validation"], TARGET_CONFIDENCE.get(c)
        if ptarget is not None and probe and probe[PROBE_STAT] < ptarget:
            out.append(
                f"- **{c}, probe confidence {probe[PROBE_STAT]:.0%} ({PROBE_STAT}; max {probe['max']:.0%}) against >= "
                f"{ptarget:.0%}**: the probe hovers at {tuple(probe['start_ned_m'])} and scores detection alone, so "
                "what fails is detection at that height (the landing itself searches from lower down)."
            )
    if not out:
        return []
    return [
        "## Targets missed, and why",
        "",
        *out,
        "",
        "Where detection fails, band by band and condition by condition, and what was measured against it: "
        'docs/performance.md, "Where perception fails" and "Night rain by augmentation" (issue 14).',
        "",
    ]


def source_label(t: dict[str, Any]) -> str:
    """A trace row's source; a UCB point moved off an evaluated one (acquisition.min_separation) says so."""
    return f"{t['source']} (moved)" if t.get("moved_from") else str(t["source"])


def migration_lines(migrations: list[dict[str, Any]]) -> list[str]:
    """One bullet per recorded ``bo_service migrate``: from which evaluation, what changed, why."""
    out = []
    for m in migrations:
        changes = ", ".join(f"`{k}` {old!r} -> {new!r}" for k, (old, new) in m.get("changes", {}).items())
        out.append(f"- from evaluation {m.get('from_index')}: {changes} (code `{(m.get('code_version') or {}).get('git_commit')}`): "
                   f"{m.get('reason')}")  # fmt: skip
    return out


def _trace_table(trace: list[dict[str, Any]]) -> list[str]:
    if not trace:
        return ["(no evaluations)"]
    conds = list(trace[0]["conditions"])
    lines = [
        "| # | source | params | " + " | ".join(conds) + " | objective (worst) | UCB gain |",
        "|---" * (len(conds) + 5) + "|",
    ]
    for t in trace:
        cells = [f"{v['successes']}/{v['trials']}" for v in t["conditions"].values()]
        gain = "-" if t["acq_gain"] is None else f"{t['acq_gain']:.3f}"
        lines.append(
            f"| {t['index']} | {source_label(t)} | {_params(t['params'])} | "
            + " | ".join(cells)
            + f" | {t['objective']:.2f} | {gain} |"
        )
    return lines


def _retrained_lines(study: dict[str, Any]) -> list[str]:
    """The validated model is the best evaluation's recipe trained again, not its own checkpoint."""
    rt = study.get("retrained")
    if not rt:
        return []

    def cpu(n: dict[str, Any] | None) -> str:
        return (
            "an unrecorded CPU kernel path" if not n else f"{n.get('cpu')} ({n.get('torch_cpu_capability')})"
        )

    return [
        f"**The validated model is evaluation {study['best_evaluation']}'s recipe trained again, not the "
        f"checkpoint the study flew.** That checkpoint was not kept, and the study trained it on "
        f"{cpu(rt.get('study_numerics'))}. Training here on {cpu(rt.get('numerics'))} gives weights sha256 "
        f"{rt['weights_sha256']}, not the study's {rt['study_weights_sha256']}: the same data, seed and "
        f"settings, another kernel path ({rt.get('note')}).",
        "",
    ]


def render_markdown(
    cfg: ExperimentConfig, study: dict[str, Any], results: dict[str, Any], analysis: dict[str, Any]
) -> str:
    region, day = analysis["shared_region"], analysis["day_only"]
    walls = analysis["wall_time_s"]
    out = [
        "# The paper's experiment: Bayesian retraining of the landing detector",
        "",
        "Generated by `python -m bo_service experiment` from the files in this folder (journal.jsonl, "
        "study/journal.jsonl, the campaign and train reports); results.json holds the same figures.",
        "",
        f"Objective: {cfg.objective.value}. Conditions {', '.join(cfg.conditions)}; validation seed "
        f"{cfg.validation_seed} ({cfg.validation_trials} trials per condition, baseline and validation on the "
        f"same starts and simulator seeds); study seed {cfg.study_seed} ({cfg.study_trials} trials per condition "
        f"per evaluation). GP-UCB kappa {cfg.kappa}, {cfg.init_points} initial points, up to {cfg.iterations} "
        f"iterations, objective = worst condition.",
        "",
        "## Landing success",
        "",
        *_minimums(cfg),
        *_success_table(cfg, results, analysis),
        "",
        "McNemar: b = trials that landed before BO and failed after, c = the reverse; "
        "p = binomtest(b, b + c, 0.5), two-sided (1 when b + c = 0).",
        "",
        "## Detection confidence at the probe " + str(tuple(cfg_probe(analysis))),
        "",
        *_confidence_table(cfg, analysis),
        "",
        "## Where trials end",
        "",
        *_outcome_table(cfg, analysis),
        "",
        *_miss_lines(cfg, results, analysis),
        "## Study",
        "",
        f"Stopped: {study['stopped']} after {study['evaluations']} evaluations. Best (highest posterior mean "
        f"of the worst condition): evaluation {study['best_evaluation']}, {_params(study['best_params'])} "
        f"(posterior {study['posterior_mean']:.3f} +- {study['posterior_std']:.3f}); paper's shared parameters: "
        f"{_params(PAPER_SHARED_PARAMS)}. Best model sha256 {study['best_model_sha256']}.",
        "",
        *_retrained_lines(study),
    ]
    if day is not None:
        out += [
            f"Day-only optimum ({day['condition']} posterior): grid maximum at {_params(day['grid_optimum'])} "
            f"(posterior mean {day['grid_optimum_posterior_mean']:.2f}); "
            f"best evaluated point by that posterior: evaluation {day['best_evaluation']} "
            f"({_params(day['best_evaluation_params'])}).",
            "",
        ]
    if region is not None:
        best = region["best"]
        out += [
            f"Shared region (every condition's posterior mean above {region['threshold']:.0%}): "
            f"{region['fraction']:.0%} of the domain"
            + ("" if best is None else f", its best point {best[list(cfg.bounds)[0]]:.3f}, "
               f"{best[list(cfg.bounds)[1]]:.3f} (worst-condition mean {best['worst_condition_mean']:.2f})")
            + ".",
            "",
        ]  # fmt: skip
    if analysis.get("migrations"):
        out += ["Settings changed while the study ran (`bo_service migrate`; earlier suggestions stand as made):", "",
                *migration_lines(analysis["migrations"]), ""]  # fmt: skip
    out += [f"![{f}]({f})" for f in analysis["figures"]]
    out += ["", "### Trace of evaluations", "", *_trace_table(analysis["trace"]), ""]
    out += [
        "## Wall time per phase",
        "",
        "| phase | wall time |",
        "|---|---|",
        *[f"| {k} | {_duration(v)} |" for k, v in walls.items()],
        f"| total | {_duration(sum(walls.values()))} |",
        "",
        "From the reports (a campaign's wall time counts its resumed pieces; a job lost to a kill is not counted).",
        "",
    ]
    return "\n".join(out)


def cfg_probe(analysis: dict[str, Any]) -> list[float]:
    for per_phase in analysis["probe"].values():
        for p in per_phase.values():
            if p:
                return list(p["start_ned_m"])
    return [40.0, 40.0, -120.0]
