"""The study store: settings plus an append-only JSONL journal of every evaluation, crash-safe.

Layout of a study directory::

    settings.json   resolved StudyConfig, written once (temp file + fsync + rename)
    journal.jsonl   one JSON object per line, appended with a single O_APPEND write + fsync
    jobs/NNNN/      a job's own outputs (landing: train and campaign reports), reused on rerun

Records are frozen dataclasses, one per ``"type"`` (``StartRecord``, ``EvalRecord``, ``BaselineRecord``,
``StopRecord``, ``MigrationRecord``), each with ``encode()`` to the JSON object of its line and ``decode_record`` back; fields a
record lacks take their defaults, so every journal written so far still reads.

Crash model: a record is either wholly in the file or not at all as long as the single ``write`` of
its line completes; a SIGKILL between launching and journalling a job loses only that job (it is
rerun, reusing the outputs it had finished). A torn last line (power loss, full disk) is reported,
skipped, and fenced off with a newline before the next append so it can never merge with a good one.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from bo_service.config import StudyConfig, settings_from_json, settings_to_json
from msgs.config import ConfigError

log = logging.getLogger(__name__)

SETTINGS_FILE = "settings.json"
JOURNAL_FILE = "journal.jsonl"
JOBS_DIR = "jobs"


class JournalError(RuntimeError):
    """A journal that cannot be used at all (not a study, unreadable)."""


class _Record:
    """One journal line: ``encode`` gives its JSON object (``type`` first, then the fields in order)."""

    TYPE: ClassVar[str]

    def encode(self) -> dict[str, Any]:
        return {"type": self.TYPE, **{f.name: getattr(self, f.name) for f in dataclasses.fields(self)}}


@dataclass(frozen=True, kw_only=True)
class StartRecord(_Record):
    """Evaluation ``index`` was launched at ``params`` (a start without an eval: running, or lost)."""

    TYPE: ClassVar[str] = "start"
    index: int
    params: dict[str, float]
    t_unix: float | None = None


@dataclass(frozen=True, kw_only=True)
class EvalRecord(_Record):
    """A finished evaluation. ``conditions``: condition -> ``objectives.ConditionResult.to_json()``;
    ``timings``: job_s, train_s, train_reused, campaigns_s; ``suggestion``: ``Suggestion.to_json()``."""

    TYPE: ClassVar[str] = "eval"
    params: dict[str, float]
    objective: float  # the aggregated success rate
    conditions: dict[str, dict[str, Any]] = field(default_factory=dict)
    model: str | None = None  # the trained checkpoint (landing objective)
    timings: dict[str, Any] = field(default_factory=dict)
    job_dir: str | None = None
    index: int
    suggestion: dict[str, Any] | None = None
    t_unix: float | None = None


@dataclass(frozen=True, kw_only=True)
class BaselineRecord(_Record):
    """The base model (or ``baseline_params``) evaluated under every condition; fields as ``EvalRecord``."""

    TYPE: ClassVar[str] = "baseline"
    params: dict[str, float] | None
    objective: float
    conditions: dict[str, dict[str, Any]] = field(default_factory=dict)
    model: str | None = None
    timings: dict[str, Any] = field(default_factory=dict)
    job_dir: str | None = None
    t_unix: float | None = None


@dataclass(frozen=True, kw_only=True)
class StopRecord(_Record):
    """A run stopped: the rule (``study.StopReason`` value) and the evaluations in the journal then."""

    TYPE: ClassVar[str] = "stop"
    reason: str
    evaluations: int
    t_unix: float | None = None


@dataclass(frozen=True, kw_only=True)
class MigrationRecord(_Record):
    """Settings changed on a study under way (``bo_service migrate``): ``changes`` maps each dotted field
    to ``[old, new]``; suggestions from ``from_index`` on follow the new settings."""

    TYPE: ClassVar[str] = "migration"
    changes: dict[str, list[Any]]
    from_index: int
    reason: str
    code_version: dict[str, Any] | None = None
    t_unix: float | None = None


JournalRecord = StartRecord | EvalRecord | BaselineRecord | StopRecord | MigrationRecord
RECORD_TYPES: dict[str, type[JournalRecord]] = {
    c.TYPE: c for c in (StartRecord, EvalRecord, BaselineRecord, StopRecord, MigrationRecord)
}


def decode_record(obj: Any) -> JournalRecord:
    """The record a line's JSON object holds; ``ValueError`` says why it is not one."""
    if not isinstance(obj, dict) or obj.get("type") not in RECORD_TYPES:
        raise ValueError(f"not a journal record (object with type {'|'.join(RECORD_TYPES)})")
    cls = RECORD_TYPES[obj["type"]]
    known = {f.name for f in dataclasses.fields(cls)}
    if "index" in known and not isinstance(obj.get("index"), int):
        raise ValueError(f"{obj['type']} record without an integer 'index'")
    try:
        return cls(**{k: v for k, v in obj.items() if k in known})
    except TypeError as exc:  # a required field is missing
        raise ValueError(f"{obj['type']} record: {exc}") from None


@dataclass
class JournalContents:
    """What a journal holds after skipping bad lines: evaluations by index, the baseline, problems."""

    evals: dict[int, EvalRecord] = field(default_factory=dict)
    starts: dict[int, StartRecord] = field(default_factory=dict)
    baseline: BaselineRecord | None = None
    stops: list[StopRecord] = field(default_factory=list)
    migrations: list[MigrationRecord] = field(default_factory=list)
    bad_lines: list[tuple[int, str]] = field(default_factory=list)  # (1-based line number, reason)
    duplicates: list[int] = field(default_factory=list)

    @property
    def in_flight(self) -> list[int]:
        """Jobs launched but not journalled as finished (running now, or lost to a crash)."""
        return sorted(set(self.starts) - set(self.evals))

    def ordered_evals(self) -> list[EvalRecord]:
        return [self.evals[i] for i in sorted(self.evals)]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write ``obj`` as JSON so that ``path`` holds either the old or the whole new content.

    Key order is kept: the order of ``bounds`` is the order of the optimiser's dimensions.
    """
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w") as fh:
        json.dump(obj, fh, indent=2, allow_nan=False)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _parse_line(raw: bytes) -> tuple[JournalRecord | None, str]:
    try:
        obj = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        return None, f"not valid JSON ({exc.__class__.__name__}: {exc})"
    try:
        return decode_record(obj), ""
    except ValueError as exc:
        return None, str(exc)


class StudyStore:
    """A study directory: settings, journal, job folders. Single writer (one ``run`` at a time)."""

    def __init__(self, root: str | Path):
        self.root = Path(root).resolve()

    @property
    def settings_path(self) -> Path:
        return self.root / SETTINGS_FILE

    @property
    def journal_path(self) -> Path:
        return self.root / JOURNAL_FILE

    def job_dir(self, name: str | int) -> Path:
        label = f"{name:04d}" if isinstance(name, int) else name
        return self.root / JOBS_DIR / label

    def exists(self) -> bool:
        return self.settings_path.is_file()

    def create(self, cfg: StudyConfig) -> None:
        if self.exists():
            raise JournalError(f"{self.root}: a study already exists here")
        (self.root / JOBS_DIR).mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.settings_path, settings_to_json(cfg))
        self.journal_path.touch()
        _fsync_dir(self.root)

    def settings(self) -> StudyConfig:
        if not self.exists():
            raise JournalError(f"{self.root}: not a study (no {SETTINGS_FILE}); create one with 'run'")
        try:
            data = json.loads(self.settings_path.read_text())
        except json.JSONDecodeError as exc:
            raise ConfigError(f"{self.settings_path}: not valid JSON ({exc})") from None
        return settings_from_json(data, str(self.settings_path))

    def update_settings(self, cfg: StudyConfig) -> None:
        write_json_atomic(self.settings_path, settings_to_json(cfg))

    def append(self, record: JournalRecord) -> None:
        """Append one record durably: one ``write`` of the whole line, then fsync."""
        line = json.dumps(record.encode(), allow_nan=False, separators=(",", ":")).encode() + b"\n"
        fd = os.open(self.journal_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            size = os.fstat(fd).st_size
            if size:
                # Fence off a torn last line so the new record starts on a line of its own.
                with open(self.journal_path, "rb") as fh:
                    fh.seek(size - 1)
                    if fh.read(1) != b"\n":
                        log.warning("%s: last line is torn; starting a new line after it", self.journal_path)
                        line = b"\n" + line
            written = os.write(fd, line)
            if written != len(line):
                raise OSError(f"short write to {self.journal_path}: {written} of {len(line)} bytes")
            os.fsync(fd)
        finally:
            os.close(fd)

    def read(self) -> JournalContents:
        """Parse the journal, skipping (and reporting) torn or foreign lines and duplicate evaluations."""
        out = JournalContents()
        if not self.journal_path.is_file():
            return out
        for lineno, raw in enumerate(self.journal_path.read_bytes().split(b"\n"), start=1):
            if not raw.strip():
                continue
            rec, why = _parse_line(raw)
            if rec is None:
                log.warning("%s line %d skipped: %s", self.journal_path, lineno, why)
                out.bad_lines.append((lineno, why))
                continue
            if isinstance(rec, EvalRecord):
                if rec.index in out.evals:
                    log.warning(
                        "%s line %d: duplicate evaluation %d ignored", self.journal_path, lineno, rec.index
                    )
                    out.duplicates.append(rec.index)
                    continue
                out.evals[rec.index] = rec
            elif isinstance(rec, StartRecord):
                out.starts[rec.index] = rec
            elif isinstance(rec, BaselineRecord):
                out.baseline = rec
            elif isinstance(rec, MigrationRecord):
                out.migrations.append(rec)
            else:
                out.stops.append(rec)
        return out
