"""Where an unfinished experiment stands, rewritten at the end of every piece: ``progress.md`` and
``progress.json`` (the baseline and validation campaigns flown so far with Wilson 95% intervals and the
probe, the study's evaluations so far, the wall time of each phase), and ``pieces.jsonl``, one line per
invocation with the code it ran (git commit, uncommitted changes or not), so that a published number
can be re-flown with the code that flew it. ``results.md`` is the finished experiment's report.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

from bo_service.experiment import Experiment, Phase
from bo_service.experiment_config import ExperimentConfig
from bo_service.experiment_markdown import migration_lines, source_label
from bo_service.experiment_report import evaluation_trace, side, wall_times
from bo_service.journal import write_json_atomic

PIECES_FILE = "pieces.jsonl"
PROGRESS_PLOT = "progress.png"


def append_piece(exp: Experiment, record: dict[str, Any]) -> None:
    """One line per invocation, fsync'd (a piece killed before it ends leaves no line: its jobs still count)."""
    with open(exp.root / PIECES_FILE, "a", encoding="utf-8") as f:
        f.write(json.dumps(record, sort_keys=True) + "\n")
        f.flush()
        os.fsync(f.fileno())


def read_pieces(exp: Experiment) -> list[dict[str, Any]]:
    path = exp.root / PIECES_FILE
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue  # a torn last line
    return out


def progress_json(exp: Experiment, cfg: ExperimentConfig) -> dict[str, Any]:
    campaigns: dict[str, dict[str, Any]] = {}
    for phase in (Phase.BASELINE, Phase.VALIDATION):
        for c in cfg.conditions:
            rec = exp.campaign(phase, c)
            if rec is not None:
                campaigns.setdefault(phase.value, {})[c] = {
                    **side(rec["result"]), "probe": rec.get("probe"), "outcomes": rec.get("outcomes"),
                    "model_sha256": rec.get("model_sha256"), "wall_s": rec.get("wall_s"),
                }  # fmt: skip
    study = exp.study
    trace = evaluation_trace(study.settings(), study.read()) if study.exists() else []
    done = [p.value for p in (Phase.BASELINE, Phase.VALIDATION)
            if all(exp.campaign(p, c) is not None for c in cfg.conditions)]  # fmt: skip
    if exp.records("study"):
        done.insert(1, Phase.STUDY.value)
    return {
        "phases_done": done,
        "campaigns": campaigns,
        "study": {"evaluations": len(trace), "budget": cfg.init_points + cfg.iterations, "trace": trace},
        "wall_time_s": wall_times(exp, cfg)
        if study.exists()
        else {
            p.value: sum(r["wall_s"] for r in exp.records("campaign") if r["phase"] == p.value)
            for p in (Phase.BASELINE, Phase.VALIDATION)
        },
        "pieces": read_pieces(exp),
        "migrations": exp.records("migration"),
        "written_unix": time.time(),
    }


def _cell(s: dict[str, Any]) -> str:
    lo, hi = s["ci95"]
    rate = s["successes"] / s["trials"] if s["trials"] else 0.0
    return f"{s['successes']}/{s['trials']} = {100 * rate:.0f}% ({100 * lo:.0f}-{100 * hi:.0f}%)"


def _probe(p: dict[str, Any] | None) -> str:
    return (
        "-" if not p or p.get("mean") is None else f"{p['mean']:.2f} (max {p.get('max', float('nan')):.2f})"
    )


def render_progress(cfg: ExperimentConfig, prog: dict[str, Any]) -> str:
    lines = [
        "# The paper's experiment: progress",
        "",
        "Unfinished: this page is rewritten at the end of every piece of `python -m bo_service experiment`"
        " (docs/experiment.md); `results.md` appears when every phase is done.",
        "",
        f"Phases done: {', '.join(prog['phases_done']) or 'none'}. Study: {prog['study']['evaluations']} of up to "
        f"{prog['study']['budget']} evaluations.",
        "",
        "## Campaigns (validation seed, paired starts)",
        "",
        "| condition | baseline (Wilson 95%) | baseline probe | after BO (Wilson 95%) | after-BO probe |",
        "|---|---|---|---|---|",
    ]
    camp = prog["campaigns"]
    for c in cfg.conditions:
        b, a = camp.get("baseline", {}).get(c), camp.get("validation", {}).get(c)
        lines.append(f"| {c} | {_cell(b) if b else 'not flown'} | {_probe(b and b['probe'])} | "
                     f"{_cell(a) if a else 'not flown'} | {_probe(a and a['probe'])} |")  # fmt: skip
    lines += ["", f"## Study evaluations so far (study seed, {cfg.study_trials} trials per condition)", ""]
    trace = prog["study"]["trace"]
    if not trace:
        lines.append("(none yet)")
    else:
        lines += [f"![the study so far]({PROGRESS_PLOT})", ""]
        conds = list(trace[0]["conditions"])
        lines.append("| # | source | scale | brightness | " + " | ".join(conds) + " | objective |")
        lines.append("|---" * (len(conds) + 5) + "|")
        for t in trace:
            cells = [f"{v['successes']}/{v['trials']}" for v in t["conditions"].values()]
            p = t["params"]
            lines.append(f"| {t['index']} | {source_label(t)} | {p.get('scale', float('nan')):.3f} | "
                         f"{p.get('brightness', float('nan')):.3f} | " + " | ".join(cells) + f" | {t['objective']:.2f} |")  # fmt: skip
    if prog.get("migrations"):
        lines += ["", "Settings changed while the study ran (`bo_service migrate`; earlier suggestions stand as made):",
                  "", *migration_lines(prog["migrations"])]  # fmt: skip
    lines += ["", "## Wall time so far", ""]
    for phase, s in prog["wall_time_s"].items():
        lines.append(f"- {phase}: {s / 60:.1f} min")
    lines += ["", "## Pieces (the code each invocation ran)", ""]
    pieces = prog["pieces"]
    if not pieces:
        lines.append("(no piece recorded)")
    for p in pieces:
        when = time.strftime("%Y-%m-%d %H:%M", time.gmtime(p.get("started_unix", 0)))
        dirty = " (with uncommitted changes)" if p.get("git_dirty") else ""
        lines.append(f"- {when} UTC, {p.get('wall_s', 0) / 60:.0f} min, commit `{p.get('git_commit')}`{dirty}: "
                     f"{p.get('new_jobs', 0)} new job(s), {p.get('status')}"
                     + (f" (line written by hand: {p['written_by_hand']})" if p.get("written_by_hand") else ""))  # fmt: skip
    return "\n".join(lines) + "\n"


def write_progress(exp: Experiment, cfg: ExperimentConfig) -> None:
    prog = progress_json(exp, cfg)
    write_json_atomic(exp.root / "progress.json", prog)
    trace = prog["study"]["trace"]
    if trace:
        from bo_service.plots import plot_progress

        plot_progress(trace, exp.root / PROGRESS_PLOT, cfg.bounds)
    (exp.root / "progress.md").write_text(render_progress(cfg, prog))
