"""The BO service's front door: a study's settings, its directory, data and base model are checked before
``run`` writes a file or starts a job (each failure is one :class:`msgs.cli.UsageError` line, status 2).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from msgs.cli import UsageError, config_refusal, flags_given
from msgs.config import ConfigError
from msgs.inputs import check_condition, check_model, check_out_dir, check_override_keys

FLAGS = {
    "conditions": "--conditions", "objective": "--objective", "aggregate": "--aggregate",
    "init_points": "--init-points", "iterations": "--iterations", "kappa": "--kappa", "trials": "--trials",
    "seed": "--seed", "executor": "--executor", "ray_address": "--address", "workers": "--workers",
    "landing.data": "--data", "landing.init_model": "--init-model",
}  # fmt: skip


def check_study_dir(path: str, must_exist: bool) -> Path:
    """An existing study (settings.json), or for ``run`` a new or empty folder; never a foreign folder."""
    from bo_service.journal import SETTINGS_FILE

    p = Path(path)
    if must_exist:
        if not (p / SETTINGS_FILE).is_file():
            why = "no such folder" if not p.exists() else f"not a study (no {SETTINGS_FILE})"
            raise UsageError("--study", path, "a study folder made by 'bo_service run'", why=why)
        return p
    check_out_dir("--study", p)
    if p.is_dir() and not (p / SETTINGS_FILE).is_file() and any(p.iterdir()):
        raise UsageError("--study", path, f"a new or empty folder, or a study ({SETTINGS_FILE})",
                         why="a non-empty folder that is not a study")  # fmt: skip
    return p


def resolved_settings(args: argparse.Namespace, overrides: dict[str, Any], set_keys: list[str]) -> Any:
    """The settings ``run`` would use (stored ones reconciled with the flags, or new ones), nothing written."""
    from bo_service.config import StudyConfig, load_study_config, reconcile
    from bo_service.journal import StudyStore

    check_override_keys(StudyConfig, set_keys)
    study = StudyStore(args.study)
    try:
        if study.exists():
            return reconcile(study.settings(), dict(overrides), str(study.settings_path))
        return load_study_config(args.config, dict(overrides))
    except ConfigError as exc:
        raise config_refusal(exc, flags_given(overrides, FLAGS, set_keys)) from None


def check_run(args: argparse.Namespace, overrides: dict[str, Any]) -> None:
    from bo_service.config import ExecutorKind, ObjectiveKind

    check_study_dir(args.study, must_exist=False)
    if args.config is not None and not Path(args.config).is_file():
        raise UsageError("--config", args.config, "a study YAML config", why="no such file")
    set_keys = [k for k, _ in args.set]
    cfg = resolved_settings(args, overrides, set_keys)
    if cfg.objective is ObjectiveKind.LANDING:
        for cond in cfg.conditions:
            check_condition("--conditions", cond)
        from groundstation.validate import check_dataset

        check_dataset("--data" if args.data else "landing.data", cfg.landing.data)
        check_model("--init-model" if args.init_model else "landing.init_model", cfg.landing.init_model)
    if cfg.executor is ExecutorKind.RAY and cfg.ray_address:
        host, colon, port = str(cfg.ray_address).rpartition(":")
        if cfg.ray_address != "auto" and (not colon or not host or not port.isdigit()):
            raise UsageError("--address", cfg.ray_address, "HOST:PORT of a Ray head, or auto")


def check_args(args: argparse.Namespace, overrides: dict[str, Any] | None = None) -> None:
    if args.command == "run":
        check_run(args, overrides or {})
        return
    check_study_dir(args.study, must_exist=True)
    if getattr(args, "out", None):
        check_out_dir("--out", args.out)
