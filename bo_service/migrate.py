"""Explicit migration of a study under way: change a setting that only governs suggestions not yet made.

A study's settings are frozen (``config.reconcile`` refuses changes on resume), because a suggestion is
a pure function of the settings, its index and the observations before it. Some settings are about how
the next point is searched for and nothing else (``MIGRATABLE_FIELDS``). Changing one is allowed, but
only as a recorded act: ``python -m bo_service migrate --out DIR --set KEY=VALUE --reason TEXT``

- the change applies from the first index that has not been launched (rounded up to a batch boundary),
  written as ``acquisition.from_index``; every suggestion already made stays what it was;
- the study journal gets a ``migration`` record (old and new values, the index, the reason, the code
  version), and for an experiment folder ``experiment.json`` changes with it and the experiment journal
  gets the same record, so progress.md and results.md can say where the rule changed;
- a finished study (the experiment journalled its best point) is refused: its suggestions are all made.

Rerunning an interrupted migration completes it (each file is written atomically, study first).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bo_service.config import StudyConfig, settings_from_json, settings_to_json
from bo_service.journal import MigrationRecord, StudyStore, write_json_atomic
from bo_service.optimiser import batch_start
from msgs.config import ConfigError

MIGRATABLE_FIELDS = frozenset({"acquisition.min_separation", "acquisition.candidates"})


@dataclass(frozen=True)
class MigrationOutcome:
    record: MigrationRecord | None  # None: the settings already held the requested values
    files: tuple[str, ...]


def next_index(cfg: StudyConfig, store: StudyStore) -> int:
    """The first index no job has been launched for, rounded up to the start of a batch."""
    contents = store.read()
    used = set(contents.evals) | set(contents.starts)
    n = max(used) + 1 if used else 0
    if n > cfg.init_points and batch_start(cfg, n) != n:
        n = batch_start(cfg, n) + cfg.workers
    return n


def _get(data: dict[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _set(data: dict[str, Any], key: str, value: Any) -> None:
    *parents, last = key.split(".")
    node = data
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value


def _changes(current: dict[str, Any], requested: dict[str, Any], source: str) -> dict[str, list[Any]]:
    for key in requested:
        if key not in MIGRATABLE_FIELDS:
            raise ConfigError(
                f"{source}: '{key}' cannot be migrated (it changes what was already measured or how); "
                f"migratable: {sorted(MIGRATABLE_FIELDS)}"
            )
    out: dict[str, list[Any]] = {}
    for key, value in requested.items():
        new = json.loads(json.dumps(value))
        old = _get(current, key)
        if old != new:
            out[key] = [old, new]
    return out


def migrate_study(
    root: str | Path, requested: dict[str, Any], reason: str, from_index: int | None = None
) -> MigrationOutcome:
    """Migrate the study in ``root``; ``from_index`` (default: the next unlaunched batch) is recorded."""
    from msgs.provenance import code_version

    store = StudyStore(root)
    cfg = store.settings()
    data = settings_to_json(cfg)
    changes = _changes(data, requested, str(store.settings_path))
    if not changes:
        return MigrationOutcome(None, ())
    if not reason.strip():
        raise ConfigError("migrate: --reason is required (it is written into the journal)")
    start = next_index(cfg, store) if from_index is None else from_index
    for key, (_old, new) in changes.items():
        _set(data, key, new)
    _set(data, "acquisition.from_index", start)
    new_cfg = settings_from_json(data, f"{store.settings_path} (migrated)")
    record = MigrationRecord(
        changes=changes, from_index=start, reason=reason, code_version=code_version(), t_unix=time.time()
    )
    store.update_settings(new_cfg)
    store.append(record)
    return MigrationOutcome(record, (str(store.settings_path), str(store.journal_path)))


def migrate_experiment(root: str | Path, requested: dict[str, Any], reason: str) -> MigrationOutcome:
    """Migrate an experiment's study and its ``experiment.json`` together (see the module doc)."""
    from bo_service.experiment import Experiment
    from bo_service.experiment_config import experiment_from_json
    from msgs.provenance import code_version

    exp = Experiment(root)
    cfg = exp.settings()
    if exp.records("study"):
        raise ConfigError(
            f"{exp.root}: the study has finished (its best point is journalled); nothing to migrate"
        )
    data = cfg.model_dump(mode="json")
    changes = _changes(data, requested, str(exp.settings_path))
    if not changes:
        return MigrationOutcome(None, ())
    files: list[str] = []
    study_rec: MigrationRecord | None = None
    if exp.study.exists():
        done = migrate_study(exp.study.root, requested, reason)
        study_rec, files = done.record, list(done.files)
        start = exp.study.settings().acquisition.from_index
    else:
        start = 0
    for key, (_old, new) in changes.items():
        _set(data, key, new)
    _set(data, "acquisition.from_index", start)
    new_cfg = experiment_from_json(data, f"{exp.settings_path} (migrated)")
    record = study_rec or MigrationRecord(
        changes=changes, from_index=start, reason=reason, code_version=code_version(), t_unix=time.time()
    )
    write_json_atomic(exp.settings_path, new_cfg.model_dump(mode="json"))
    exp.append(record.encode())
    files += [str(exp.settings_path), str(exp.journal_path)]
    return MigrationOutcome(record, tuple(files))


def migrate(root: str | Path, requested: dict[str, Any], reason: str) -> MigrationOutcome:
    """An experiment folder (``experiment.json``) or a plain study folder (``settings.json``)."""
    from bo_service.experiment_config import SETTINGS_FILE as EXPERIMENT_FILE

    root = Path(root)
    if (root / EXPERIMENT_FILE).is_file():
        return migrate_experiment(root, requested, reason)
    if StudyStore(root).exists():
        return migrate_study(root, requested, reason)
    raise ConfigError(f"{root}: neither an experiment (experiment.json) nor a study (settings.json)")
