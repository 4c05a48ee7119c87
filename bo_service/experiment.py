"""The paper's experiment, end to end and resumable: baseline, BO study, validation, report.

Layout of an experiment directory (``python -m bo_service experiment --out DIR``)::

    experiment.json   resolved ExperimentConfig, written once (temp file + fsync + rename)
    journal.jsonl     one record per finished job, appended with one O_APPEND write + fsync
    baseline/<cond>/  the shipped model's campaign (validation seed) and its report
    study/            a BO study directory (bo_service.runner): settings, its own journal, jobs/NNNN/
    best/model.pt     the best evaluation's checkpoint (landing objective)
    validation/<cond>/  the best model's campaign on the validation seed (same starts as the baseline)
    results.md, results.json, analysis.json, plots/   the report, rebuilt from the files above

Phases run in order and each is a list of jobs; a job is journalled when it has finished and never
run again. Baseline and validation jobs are BO baseline jobs (``jobs.run_job`` through the BO service's
executors) with one condition each; the study is ``study.run_study`` on ``study/``. A kill -9 loses at
most the job in flight, and with ``--resume`` in ``campaign_extra_args`` (the default) only its trial in
flight: a rerun resumes the campaign, the study re-plans the same suggestion. A killed-and-resumed run
journals what an uninterrupted one does apart from the timing fields (``t_unix``, ``wall_s``,
``wall_time_s``, ``reused``, a trial's ``worker``; and a real campaign's ``probe``, whose companion
status is sampled on the wall clock). ``max_wall_time_s`` stops launching jobs (and study batches) after
that long; the next invocation continues.
"""

from __future__ import annotations

import enum
import json
import logging
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bo_service.config import RESUMABLE_FIELDS as STUDY_RESUMABLE
from bo_service.config import ObjectiveKind
from bo_service.executors import make_executor
from bo_service.experiment_config import (
    RESUMABLE_FIELDS,
    SETTINGS_FILE,
    ExperimentConfig,
    campaign_config,
    experiment_from_json,
    load_experiment_config,
    reconcile_experiment,
    study_config,
)
from bo_service.jobs import Job
from bo_service.journal import JournalError, StudyStore, write_json_atomic
from bo_service.landing import JobError
from msgs.config import ConfigError

log = logging.getLogger(__name__)

JOURNAL_FILE = "journal.jsonl"
STUDY_DIR = "study"
BEST_MODEL = "best/model.pt"
RESULTS_FILE = "results.json"
GITIGNORE = """\
# Committed: settings, journals, train and campaign reports, logs, plots, results, best/model.pt.
# Not committed: per-trial truth CSVs, telemetry logs and recordings, pinned model copies, checkpoints
# of every other evaluation (each rebuilds bit for bit: bo_service reproduce), reproduce and ship runs.
truth.csv
*.tlog
*.mcap
model/
study/jobs/*/model.pt
reproduce/
ship/
"""


class Phase(enum.StrEnum):
    BASELINE = "baseline"
    STUDY = "study"
    VALIDATION = "validation"
    REPORT = "report"


class Interrupted(KeyboardInterrupt):
    """A piece stopped by a signal (``experiment`` turns SIGTERM into this, SIGINT is KeyboardInterrupt):
    the piece is recorded as interrupted and the next invocation redoes the job in flight."""

    def __init__(self, signame: str = "SIGINT"):
        super().__init__(signame)
        self.signame = signame


@dataclass(frozen=True)
class ExperimentOutcome:
    finished: bool
    phase: Phase  # the phase reached (REPORT when finished)
    new_jobs: int


class Experiment:
    """An experiment directory: settings, journal, phase folders. Single writer."""

    def __init__(self, root: str | Path):
        self.root = Path(root).resolve()

    @property
    def settings_path(self) -> Path:
        return self.root / SETTINGS_FILE

    @property
    def journal_path(self) -> Path:
        return self.root / JOURNAL_FILE

    @property
    def study(self) -> StudyStore:
        return StudyStore(self.root / STUDY_DIR)

    def exists(self) -> bool:
        return self.settings_path.is_file()

    def create(self, cfg: ExperimentConfig) -> None:
        if self.exists():
            raise JournalError(f"{self.root}: an experiment already exists here")
        self.root.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.settings_path, cfg.model_dump(mode="json"))  # first: the folder is now ours
        self.ensure_gitignore()
        self.journal_path.touch()

    def ensure_gitignore(self) -> None:
        if not (self.root / ".gitignore").is_file():
            (self.root / ".gitignore").write_text(GITIGNORE)

    def settings(self) -> ExperimentConfig:
        if not self.exists():
            raise JournalError(f"{self.root}: not an experiment (no {SETTINGS_FILE})")
        try:
            data = json.loads(self.settings_path.read_text())
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{self.settings_path}: not valid JSON ({exc})") from None
        return experiment_from_json(data, str(self.settings_path))

    def append(self, record: dict[str, Any]) -> None:
        """One ``write`` of the whole line, then fsync; a torn last line is fenced off first."""
        line = json.dumps(record, allow_nan=False, separators=(",", ":")).encode() + b"\n"
        fd = os.open(self.journal_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            size = os.fstat(fd).st_size
            if size:
                with open(self.journal_path, "rb") as fh:
                    fh.seek(size - 1)
                    if fh.read(1) != b"\n":
                        log.warning("%s: last line is torn; starting a new line after it", self.journal_path)
                        line = b"\n" + line
            if os.write(fd, line) != len(line):
                raise OSError(f"short write to {self.journal_path}")
            os.fsync(fd)
        finally:
            os.close(fd)

    def records(self, kind: str | None = None) -> list[dict[str, Any]]:
        """The journal's records in order (torn or foreign lines skipped with a warning)."""
        out = []
        if not self.journal_path.is_file():
            return out
        for lineno, raw in enumerate(self.journal_path.read_bytes().split(b"\n"), start=1):
            if not raw.strip():
                continue
            try:
                rec = json.loads(raw)
            except (UnicodeDecodeError, json.JSONDecodeError):
                log.warning("%s line %d skipped: not valid JSON", self.journal_path, lineno)
                continue
            if isinstance(rec, dict) and (kind is None or rec.get("type") == kind):
                out.append(rec)
        return out

    def campaign(self, phase: Phase, condition: str) -> dict[str, Any] | None:
        for rec in self.records("campaign"):
            if rec.get("phase") == phase.value and rec.get("condition") == condition:
                return rec
        return None

    def rel(self, path: str | Path | None) -> str | None:
        if path is None:
            return None
        return os.path.relpath(Path(path).resolve(), self.root)


def open_experiment(
    root: str | Path, config_path: str | Path | None, overrides: dict[str, Any]
) -> tuple[Experiment, ExperimentConfig]:
    """Create the experiment from config + overrides, or reopen it (stored settings win; only
    ``RESUMABLE_FIELDS`` may differ, for this invocation)."""
    exp = Experiment(root)
    if not exp.exists():  # where and how long this piece runs is not stored: it applies to this piece only
        fixed = {k: v for k, v in overrides.items() if k not in RESUMABLE_FIELDS}
        exp.create(load_experiment_config(config_path, fixed))
    exp.ensure_gitignore()  # a kill between the settings and the .gitignore
    return exp, reconcile_experiment(exp.settings(), overrides, str(exp.settings_path))


def read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


class ExperimentRunner:
    """Runs the phases in order, skipping finished jobs; ``max_wall_time_s`` counts from construction."""

    def __init__(self, exp: Experiment, cfg: ExperimentConfig):
        self.exp, self.cfg = exp, cfg
        self.t0 = time.monotonic()
        self.new_jobs = 0

    def time_left(self) -> float | None:
        if self.cfg.max_wall_time_s is None:
            return None
        return self.cfg.max_wall_time_s - (time.monotonic() - self.t0)

    def _out_of_time(self) -> bool:
        left = self.time_left()
        return left is not None and left <= 0

    def campaign_phase(self, phase: Phase, model: str | None, params: dict[str, float] | None) -> bool:
        """One BO baseline job per condition (``model`` or synthetic ``params``); False when out of time."""
        for condition in self.cfg.conditions:
            if self.exp.campaign(phase, condition) is not None:
                continue
            if self._out_of_time():
                return False
            scfg = campaign_config(self.cfg, condition, model, params)
            job = Job(None, None, str(self.exp.root / phase.value / condition))
            log.info("%s: %s, %d trials, seed %d", phase.value, condition, scfg.trials, scfg.seed)
            with make_executor(scfg) as executor:
                ((_job, record, error),) = list(executor.run([job]))
            if error is not None:
                raise JobError(f"{phase.value} {condition}: {error}") from error
            self.exp.append(self._campaign_record(phase, condition, record))
            self.new_jobs += 1
        return True

    def _campaign_record(self, phase: Phase, condition: str, record: dict[str, Any]) -> dict[str, Any]:
        result = dict(record["conditions"][condition])
        report = read_json(Path(result["report"])) if result.get("report") else {}
        result["report"] = self.exp.rel(result.get("report"))
        return {
            "type": "campaign",
            "phase": phase.value,
            "condition": condition,
            "seed": self.cfg.validation_seed,
            "params": record.get("params"),
            "model": self.exp.rel(record.get("model")),
            "model_sha256": report.get("model_sha256"),
            "result": result,
            "outcomes": report.get("outcomes"),
            "probe": report.get("extreme_start_confidence"),
            "wall_s": float(report.get("wall_time_s", result.get("wall_time_s", 0.0))),
            "t_unix": time.time(),
        }

    def study_phase(self) -> bool:
        """Run (or resume) the BO study to a stopping rule and journal its best point; False: out of time."""
        if self.exp.records("study"):
            return True
        left = self.time_left()
        if left is not None and left <= 0:
            return False
        study = self.exp.study
        wanted = study_config(self.cfg, max_wall_time_s=left)
        if not study.exists():
            study.create(wanted)
        else:
            stored = study.settings()
            drop = set(STUDY_RESUMABLE)
            if stored.model_dump(mode="json", exclude=drop) != wanted.model_dump(mode="json", exclude=drop):
                raise ConfigError(f"{study.settings_path}: not the study these experiment settings make")
            if stored != wanted:
                study.update_settings(wanted)  # this piece's executor and wall-time budget
        from bo_service.runner import StopReason, run_study

        outcome = run_study(study.root, None, {})
        self.new_jobs += outcome.new_evaluations
        if outcome.stop_reason is StopReason.WALL_TIME:
            return False
        self.exp.append(self._study_record(outcome.stop_reason.value))
        return True

    def _study_record(self, stopped: str) -> dict[str, Any]:
        from bo_service.analysis import best_record
        from groundstation.campaign.report import file_sha256

        study = self.exp.study
        scfg, contents = study.settings(), study.read()
        best = best_record(scfg, contents)
        if best is None:
            raise JobError(f"{study.root}: the study stopped ({stopped}) without an evaluation")
        model, model_sha, weights_sha, retrained = None, None, None, None
        if self.cfg.objective is ObjectiveKind.LANDING:
            job_dir = study.job_dir(best["index"])
            recorded = read_json(job_dir / "train.json")
            weights_sha = recorded.get("weights_sha256")
            src = Path(best["model"]) if best.get("model") else job_dir / "model.pt"
            if not src.is_file():
                src = job_dir / Path(str(best.get("model"))).name
            if not src.is_file():  # checkpoints are not committed: a fresh clone rebuilds it (_rebuild)
                src, retrained = self._rebuild(scfg, best["index"], best["params"], recorded)
                if retrained is not None:
                    weights_sha = retrained["weights_sha256"]
            dest = self.exp.root / BEST_MODEL
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest)
            model, model_sha = BEST_MODEL, file_sha256(dest)
        return {
            "type": "study",
            "stopped": stopped,
            "evaluations": len(contents.evals),
            "best_evaluation": best["index"],
            "best_params": best["params"],
            "best_objective": best["objective"],
            "posterior_mean": best["posterior_mean"],
            "posterior_std": best["posterior_std"],
            "best_model": model,
            "best_model_sha256": model_sha,
            "weights_sha256": weights_sha,
            **({} if retrained is None else {"retrained": retrained}),
            "t_unix": time.time(),
        }

    def _rebuild(
        self, scfg: Any, index: int, params: dict[str, float], recorded: dict[str, Any]
    ) -> tuple[Path, dict[str, Any] | None]:
        """Retrain evaluation ``index`` into ship/NNNN and check its weights against its recorded train
        report. Bit-identical: (checkpoint, None). Weights that differ on the same CPU kernel path, or
        with no kernel path recorded for the rebuild, stop the piece (JobError). Weights that differ
        because the study trained it on another kernel path (or one it did not record, before the
        'numerics' field) are that evaluation's recipe trained again here: (checkpoint, what differs),
        and the study record, results.md and ``ship`` say so."""
        from bo_service.experiment_reproduce import retrain_evaluation
        from groundstation.numerics import same_path

        work = self.exp.root / "ship" / f"{index:04d}"
        log.info("study: evaluation %d's checkpoint is not here; retraining it into %s", index, work)
        rt = retrain_evaluation(scfg, params, work, recorded)
        if rt.same:
            return rt.checkpoint, None
        rebuilt = read_json(work / "train.json")
        mismatch = (f"evaluation {index} rebuilt with weights_sha256 {rt.rebuilt_sha}, the study recorded "
                    f"{rt.recorded_sha} ({rt.note})")  # fmt: skip
        if not rebuilt.get("numerics") or same_path(recorded.get("numerics"), rebuilt["numerics"]):
            raise JobError(mismatch)
        log.warning("%s: validating that recipe trained again on this CPU", mismatch)
        return rt.checkpoint, {
            "study_weights_sha256": rt.recorded_sha,
            "weights_sha256": rt.rebuilt_sha,
            "study_numerics": recorded.get("numerics"),
            "numerics": rebuilt["numerics"],
            "note": rt.note,
        }

    def run(self) -> ExperimentOutcome:
        if not self.campaign_phase(Phase.BASELINE, self.cfg.model, None):
            return ExperimentOutcome(False, Phase.BASELINE, self.new_jobs)
        if not self.study_phase():
            return ExperimentOutcome(False, Phase.STUDY, self.new_jobs)
        best = self.exp.records("study")[0]
        landing = self.cfg.objective is ObjectiveKind.LANDING
        model = str(self.exp.root / best["best_model"]) if landing else None
        if not self.campaign_phase(Phase.VALIDATION, model, None if landing else best["best_params"]):
            return ExperimentOutcome(False, Phase.VALIDATION, self.new_jobs)
        from bo_service.experiment_report import write_results

        files = write_results(self.exp, self.cfg)
        if not self.exp.records("report"):
            self.exp.append({"type": "report", "files": sorted(files), "t_unix": time.time()})
        return ExperimentOutcome(True, Phase.REPORT, self.new_jobs)


def run_experiment(
    root: str | Path, config_path: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> ExperimentOutcome:
    """Create or resume the experiment in ``root`` and run it as far as its wall-time budget allows; each
    invocation is recorded in ``pieces.jsonl`` with its code version, and ``progress.md`` is rewritten."""
    from bo_service.experiment_progress import append_piece, write_progress
    from msgs.provenance import code_version

    exp, cfg = open_experiment(root, config_path, overrides or {})
    started, t0 = time.time(), time.monotonic()
    runner = ExperimentRunner(exp, cfg)
    status = "failed"  # a piece killed by SIGKILL writes no line (its finished jobs still count)
    try:
        outcome = runner.run()
        status = (
            "finished" if outcome.finished else f"stopped at phase {outcome.phase.value} (wall-time budget)"
        )
        return outcome
    except KeyboardInterrupt as exc:
        status = f"interrupted ({getattr(exc, 'signame', 'SIGINT')}): the job in flight is redone on resume"
        raise
    finally:
        append_piece(exp, {
            "started_unix": started, "wall_s": time.monotonic() - t0, "new_jobs": runner.new_jobs,
            "status": status, "max_wall_time_s": cfg.max_wall_time_s, "executor": cfg.executor.value,
            **code_version(),
        })  # fmt: skip
        write_progress(exp, cfg)
