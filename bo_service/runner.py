"""The optimisation loop: resume from the journal, plan a batch, run it, journal each result, stop.

Each pass: read what the journal holds, apply the stopping rules, find the first batch with an index
not yet evaluated, re-plan that batch from the observations before it (``optimiser.plan_batch``; the
plan of a half-finished batch is the one the crashed run made, because it is a pure function of the
journal), run the missing jobs and journal each as it finishes.

Stopping rules, all in ``StudyRunner.next_batch``, checked before each batch in this order: a GP-UCB
evaluation (index >= ``init_points``) reached ``stop.success_threshold`` (as in the paper's Algorithm 1,
the threshold is tested inside the optimisation loop, so the random initial design is always evaluated in
full and the GP has something to fit); ``max_wall_time_s`` of this invocation has passed; the budget
(``init_points + iterations``) is spent; the batch's first UCB suggestion gains less than
``stop.acq_gain_eps`` over the best posterior mean (for UCB the raw maximum is never near zero, so
"max acquisition < eps" is read as this optimistic improvement).
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bo_service.config import StudyConfig, load_study_config, reconcile
from bo_service.executors import Executor, make_executor
from bo_service.jobs import Job
from bo_service.journal import EvalRecord, StartRecord, StopRecord, StudyStore, decode_record
from bo_service.landing import JobError
from bo_service.objectives import observation_from_record
from bo_service.optimiser import Observation, Suggestion, SuggestionSource, batch_indices, plan_batch

log = logging.getLogger(__name__)


class StopReason(enum.StrEnum):
    BUDGET = "budget"
    ACQ_BELOW_EPS = "acquisition_below_eps"
    SUCCESS_THRESHOLD = "success_threshold"
    WALL_TIME = "wall_time"


@dataclass(frozen=True)
class RunOutcome:
    stop_reason: StopReason
    evaluations: int  # in the journal now
    new_evaluations: int  # run by this invocation
    skipped_lines: int  # torn or foreign journal lines reported and skipped


def open_study(
    root: str | Path, config_path: str | Path | None, overrides: Mapping[str, Any]
) -> tuple[StudyStore, StudyConfig]:
    """Create the study from config + overrides, or reopen it (stored settings win; see ``reconcile``)."""
    study = StudyStore(root)
    if study.exists():
        stored = study.settings()
        cfg = reconcile(stored, dict(overrides), str(study.settings_path))
        if cfg != stored:
            study.update_settings(cfg)
        if config_path is not None:
            log.info("%s: existing study, settings come from %s", root, study.settings_path)
        return study, cfg
    study.create(load_study_config(config_path, dict(overrides)))
    return study, study.settings()  # exactly what a resumed run will read


def _batch_starts(cfg: StudyConfig) -> list[int]:
    return [*range(0, cfg.init_points, cfg.workers), *range(cfg.init_points, cfg.budget, cfg.workers)]


def _next_batch(cfg: StudyConfig, evals: Mapping[int, Any]) -> int | None:
    for start in _batch_starts(cfg):
        if any(i not in evals for i in batch_indices(cfg, start)):
            return start
    return None


def observations_before(cfg: StudyConfig, evals: Mapping[int, EvalRecord], start: int) -> list[Observation]:
    return [observation_from_record(cfg, evals[i]) for i in sorted(evals) if i < start]


class StudyRunner:
    """Runs one study to a stopping rule with a given executor; journals as it goes."""

    def __init__(self, study: StudyStore, cfg: StudyConfig, executor: Executor):
        self.study, self.cfg, self.executor = study, cfg, executor
        self.new_evaluations = 0

    def _job(self, index: int | None, params: dict[str, float] | None) -> Job:
        return Job(index, params, str(self.study.job_dir("baseline" if index is None else index)))

    def run_baseline(self) -> None:
        log.info("baseline: evaluating the base model under %s", ", ".join(self.cfg.conditions))
        for _job, record, error in self.executor.run([self._job(None, None)]):
            if error is not None:
                raise JobError(f"baseline job failed: {error}") from error
            self.study.append(dataclasses.replace(decode_record(record), t_unix=time.time()))

    def next_batch(self, evals: Mapping[int, EvalRecord], t0: float) -> StopReason | list[Suggestion]:
        """The stopping rules, in order (see the module doc), else the plan of the next batch."""
        threshold = self.cfg.stop.success_threshold
        if any(
            i >= self.cfg.init_points and observation_from_record(self.cfg, r).value >= threshold
            for i, r in evals.items()
        ):
            return StopReason.SUCCESS_THRESHOLD
        if self.cfg.max_wall_time_s is not None and time.monotonic() - t0 > self.cfg.max_wall_time_s:
            return StopReason.WALL_TIME
        start = _next_batch(self.cfg, evals)
        if start is None:
            return StopReason.BUDGET
        plan = plan_batch(self.cfg, start, observations_before(self.cfg, evals, start))
        first = plan[0]
        if first.source is SuggestionSource.UCB and first.acq_gain < self.cfg.stop.acq_gain_eps:
            log.info(
                "stop: UCB gain %.4g < eps %.4g at evaluation %d",
                first.acq_gain,
                self.cfg.stop.acq_gain_eps,
                first.index,
            )
            return StopReason.ACQ_BELOW_EPS
        return plan

    def run_batch(self, plan: list[Suggestion], evals: dict[int, EvalRecord]) -> None:
        for s in plan:
            if s.index in evals and evals[s.index].params != s.params:
                log.warning(
                    "evaluation %d: journal params %s differ from the re-planned %s (kept the journal's)",
                    s.index,
                    evals[s.index].params,
                    s.params,
                )
        todo = [s for s in plan if s.index not in evals]
        by_index = {s.index: s for s in todo}
        for s in todo:
            self.study.append(StartRecord(index=s.index, params=s.params, t_unix=time.time()))
        errors = []
        for job, record, error in self.executor.run([self._job(s.index, s.params) for s in todo]):
            if error is not None:
                log.error("evaluation %d failed: %s", job.index, error)
                errors.append(f"evaluation {job.index}: {error}")
                continue
            rec = dataclasses.replace(
                decode_record(record), suggestion=by_index[job.index].to_json(), t_unix=time.time()
            )
            self.study.append(rec)
            evals[job.index] = rec
            self.new_evaluations += 1
            best = max(observation_from_record(self.cfg, r).value for r in evals.values())
            log.info("evaluation %d %s -> %.3f (best %.3f)", job.index, _fmt(job.params), rec.objective, best)
        if errors:
            raise JobError("; ".join(errors))

    def run(self) -> StopReason:
        t0 = time.monotonic()
        contents = self.study.read()
        if self.cfg.baseline and contents.baseline is None:
            self.run_baseline()
        evals = dict(contents.evals)
        while True:
            plan = self.next_batch(evals, t0)
            if isinstance(plan, StopReason):
                return plan
            self.run_batch(plan, evals)


def _fmt(params: Mapping[str, float] | None) -> str:
    return "(" + ", ".join(f"{k}={v:.3f}" for k, v in (params or {}).items()) + ")"


def run_study(
    root: str | Path, config_path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> RunOutcome:
    """Create or resume the study in ``root`` and run it to a stopping rule (the ``run`` command)."""
    study, cfg = open_study(root, config_path, overrides or {})
    skipped = len(study.read().bad_lines)
    with make_executor(cfg) as executor:
        runner = StudyRunner(study, cfg, executor)
        reason = runner.run()
    contents = study.read()
    last = contents.stops[-1] if contents.stops else None
    n = len(contents.evals)
    if last is None or last.reason != reason.value or last.evaluations != n:
        study.append(StopRecord(reason=reason.value, evaluations=n, t_unix=time.time()))
    log.info("stopped (%s) after %d evaluations, %d new", reason.value, n, runner.new_evaluations)
    return RunOutcome(reason, n, runner.new_evaluations, skipped)
