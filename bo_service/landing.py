"""The landing evaluation job: fine-tune at (scale, brightness), then a campaign per condition.

Both steps are ground-station subprocesses (interface 6), so the process boundary is the contract:

    <command> train --data D --init BASE --scale s --brightness b --seed k --out JOB --report JOB/train.json
    <command> campaign --model CKPT --condition c --trials N --seed S --report JOB/campaign_c.json --out JOB/campaign_c

Idempotency: a step is finished when its report parses and holds what the next step needs (train: a
checkpoint that exists; campaign: ``complete`` not false, ``success_rate`` and all ``trials`` rows). A rerun after a crash reuses finished
steps and redoes the others, deleting a half-written report first (with ``--resume`` in
``campaign_extra_args`` the campaign keeps its finished trials instead and flies the rest). Every step's output goes to
``JOB/<step>.log``. Children get PR_SET_PDEATHSIG (Linux) so a SIGKILLed service does not leave
trainers running; on other systems they run to completion and their report is reused on the rerun.
"""

from __future__ import annotations

import ctypes
import json
import logging
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from bo_service.config import StudyConfig
from bo_service.objectives import ConditionResult

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1
try:  # resolved here, not in the child: between fork and exec only the prctl call itself runs
    _PRCTL = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _PRCTL = None
LOG_TAIL_CHARS = 2000


class JobError(RuntimeError):
    """A job step failed: the message names the step, its exit status, and the tail of its log."""


def _die_with_parent() -> None:
    """Runs in the child between fork and exec: ask the kernel to SIGKILL it when its parent dies."""
    if _PRCTL is not None:
        _PRCTL(_PR_SET_PDEATHSIG, int(signal.SIGKILL))


def _read_report(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def _checkpoint_path(job_dir: Path, report: Mapping[str, Any]) -> Path | None:
    ckpt = report.get("checkpoint")
    if not isinstance(ckpt, str) or not ckpt:
        return None
    for candidate in (job_dir / ckpt, Path(ckpt)):
        if candidate.is_file():
            return candidate.resolve()
    return None


def _campaign_done(report: Mapping[str, Any] | None, trials: int) -> bool:
    """A finished campaign: the campaign writes its report after every trial, ``complete: false`` until
    the last one, so a report left by an interrupted campaign is redone, not taken for a result."""
    if not report or report.get("complete", True) is not True:
        return False
    rows = report.get("trials")
    return (
        isinstance(report.get("success_rate"), int | float) and isinstance(rows, list) and len(rows) == trials
    )


def command_prefix(cfg: StudyConfig) -> list[str]:
    return [part.replace("{python}", sys.executable) for part in cfg.landing.command]


def run_step(cmd: list[str], log_path: Path, timeout_s: float, step: str) -> float:
    """Run one step to completion, its output in ``log_path``; returns its wall time (s)."""
    log.info("job step %s: %s", step, " ".join(cmd))
    t0 = time.perf_counter()
    with open(log_path, "ab") as out:
        try:
            proc = subprocess.run(
                cmd,
                stdout=out,
                stderr=subprocess.STDOUT,
                timeout=timeout_s,
                preexec_fn=_die_with_parent,
                check=False,
            )
        except subprocess.TimeoutExpired:
            raise JobError(f"{step}: no result within {timeout_s:.0f} s (log {log_path})") from None
        except OSError as exc:
            raise JobError(f"{step}: cannot start {cmd[0]!r}: {exc}") from None
    if proc.returncode != 0:
        tail = log_path.read_text(errors="replace")[-LOG_TAIL_CHARS:]
        raise JobError(f"{step}: exit status {proc.returncode} (log {log_path}):\n{tail}")
    return time.perf_counter() - t0


def train_step(cfg: StudyConfig, params: Mapping[str, float], job_dir: Path) -> tuple[Path, float, bool]:
    """Fine-tune (or reuse a finished fine-tune); returns (checkpoint, wall time s, reused)."""
    report_path = job_dir / "train.json"
    report = _read_report(report_path)
    if report is not None and (ckpt := _checkpoint_path(job_dir, report)) is not None:
        return ckpt, 0.0, True
    report_path.unlink(missing_ok=True)
    cmd = [*command_prefix(cfg), "train", "--data", cfg.landing.data, "--init", cfg.landing.init_model]
    for name in cfg.bounds:
        cmd += [f"--{name}", repr(float(params[name]))]
    cmd += ["--seed", str(cfg.seed), "--out", str(job_dir), "--report", str(report_path)]
    cmd += list(cfg.landing.train_extra_args)
    wall = run_step(cmd, job_dir / "train.log", cfg.landing.step_timeout_s, "train")
    report = _read_report(report_path)
    if report is None or (ckpt := _checkpoint_path(job_dir, report)) is None:
        raise JobError(f"train: exit status 0 but {report_path} has no existing 'checkpoint'")
    return ckpt, wall, False


def _trial_scalars(trials: list[Any]) -> list[dict[str, Any]]:
    out = []
    for t in trials:
        if isinstance(t, dict):
            out.append({k: v for k, v in t.items() if isinstance(v, bool | int | float | str) or v is None})
        else:
            out.append({"success": bool(t)})
    return out


def _condition_result(report: Mapping[str, Any], path: Path, wall_s: float, reused: bool) -> ConditionResult:
    trials = report["trials"]
    n = len(trials)
    if n == 0:
        raise JobError(f"campaign report {path} lists no trials")
    successes = report.get("successes")
    if not isinstance(successes, int) or isinstance(successes, bool):
        successes = round(float(report["success_rate"]) * n)
    sim = report.get("sim_time_s")
    return ConditionResult(
        successes=float(successes),
        trials=n,
        per_trial=_trial_scalars(trials),
        report=str(path),
        wall_time_s=wall_s,
        sim_time_s=float(sim) if isinstance(sim, int | float) else None,
        reused=reused,
    )


def campaign_step(cfg: StudyConfig, model: Path, condition: str, job_dir: Path) -> ConditionResult:
    """One campaign with the study's seed (common random starts), or its finished report."""
    report_path = job_dir / f"campaign_{condition}.json"
    report = _read_report(report_path)
    if _campaign_done(report, cfg.trials):
        return _condition_result(report, report_path, 0.0, True)
    if "--resume" not in cfg.landing.campaign_extra_args:  # with it, the campaign keeps its finished trials
        report_path.unlink(missing_ok=True)
    cmd = [*command_prefix(cfg), "campaign", "--model", str(model), "--condition", condition]
    cmd += ["--trials", str(cfg.trials), "--seed", str(cfg.seed), "--report", str(report_path)]
    cmd += ["--out", str(job_dir / f"campaign_{condition}"), *cfg.landing.campaign_extra_args]
    wall = run_step(
        cmd, job_dir / f"campaign_{condition}.log", cfg.landing.step_timeout_s, f"campaign {condition}"
    )
    report = _read_report(report_path)
    if not _campaign_done(report, cfg.trials):
        raise JobError(
            f"campaign {condition}: exit status 0 but {report_path} is not a complete report of {cfg.trials} trials"
        )
    return _condition_result(report, report_path, wall, False)


def landing_job(
    cfg: StudyConfig, params: Mapping[str, float] | None, job_dir: Path
) -> tuple[dict[str, ConditionResult], dict[str, Any]]:
    """Train (skipped for the baseline, ``params`` None) then campaign per condition.

    Returns the per-condition results and ``{"model": path, "train_s": s, "train_reused": bool}``.
    """
    job_dir.mkdir(parents=True, exist_ok=True)
    if params is None:
        model, train_s, reused = Path(cfg.landing.init_model).resolve(), 0.0, True
        if not model.is_file():
            raise JobError(f"baseline: base model {model} not found (landing.init_model)")
    else:
        model, train_s, reused = train_step(cfg, params, job_dir)
    results = {c: campaign_step(cfg, model, c, job_dir) for c in cfg.conditions}
    return results, {"model": str(model), "train_s": train_s, "train_reused": reused}
