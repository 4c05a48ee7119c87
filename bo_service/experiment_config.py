"""The paper's experiment settings (``configs/experiment.yaml``): one validated, frozen config.

An experiment directory stores the resolved settings it was created with (``experiment.json``); a
resumed experiment refuses any change except where the jobs run and this piece's wall-time budget
(``RESUMABLE_FIELDS``). ``study_config`` and ``campaign_config`` turn these settings into the
``StudyConfig`` of the BO study and of each baseline/validation campaign job, so those phases run
through the BO service's own job and executor code.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, field_validator, model_validator

from bo_service.config import (
    AcquisitionConfig,
    AnalysisConfig,
    ExecutorKind,
    GPConfig,
    ObjectiveKind,
    StopConfig,
    StudyConfig,
    SyntheticConfig,
)
from msgs.config import ConfigError, FrozenConfig, format_validation_error, load_config

DEFAULT_EXPERIMENT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "experiment.yaml"
SETTINGS_FILE = "experiment.json"

# Where and for how long this piece runs: never a result.
RESUMABLE_FIELDS = frozenset({"executor", "ray_address", "max_wall_time_s"})


class ExperimentConfig(FrozenConfig):
    conditions: tuple[str, ...] = Field(
        ("day", "night", "night_rain"), min_length=1, description="campaign conditions of every phase"
    )
    day_condition: str = Field("day", description="the condition of the day-only optimum")
    objective: ObjectiveKind = Field(
        ObjectiveKind.LANDING, description="landing | synthetic (the BO service's test objective)"
    )
    model: str = Field("models/helipad.pt", description="the shipped detector: baseline and the study's base")
    data: str = Field(
        "out/data/synth_n500_s0", description="training data of every BO evaluation (never SITL frames)"
    )
    validation_seed: int = Field(
        1_000_003, ge=0, le=2**31 - 1, description="campaign seed of the baseline and validation phases"
    )
    validation_trials: int = Field(
        50, ge=1, le=10_000, description="trials per condition, baseline/validation"
    )
    study_seed: int = Field(0, ge=0, le=2**31 - 1, description="BO study seed: its campaigns and training")
    study_trials: int = Field(10, ge=1, le=10_000, description="trials per condition per BO evaluation")
    init_points: int = Field(5, ge=1, le=1000, description="seeded random points before GP-UCB")
    iterations: int = Field(30, ge=0, le=10_000, description="GP-UCB evaluations after the initial points")
    kappa: float = Field(2.576, ge=0.0, description="UCB exploration weight")
    bounds: dict[str, tuple[float, float]] = Field(
        default_factory=lambda: {"scale": (0.0, 1.0), "brightness": (0.0, 1.0)},
        description="decision variables (train flags --<name>)",
    )
    stop: StopConfig = Field(default_factory=StopConfig)
    acquisition: AcquisitionConfig = Field(default_factory=AcquisitionConfig)
    gp: GPConfig = Field(default_factory=GPConfig)
    analysis: AnalysisConfig = Field(default_factory=AnalysisConfig)
    synthetic: SyntheticConfig = Field(default_factory=SyntheticConfig)
    baseline_params: dict[str, float] = Field(
        default_factory=lambda: {"scale": 0.0, "brightness": 0.0},
        description="synthetic objective only: the 'shipped model' is this point",
    )
    command: tuple[str, ...] = Field(
        ("{python}", "-m", "groundstation"), min_length=1, description="ground-station command prefix"
    )
    train_extra_args: tuple[str, ...] = Field(("--no-progress",), description="appended to every 'train'")
    campaign_extra_args: tuple[str, ...] = Field(
        ("--no-progress", "--resume"),
        description="appended to every 'campaign'; --resume keeps a killed campaign's finished trials",
    )
    step_timeout_s: float = Field(
        14_400.0, gt=0.0, description="wall-clock limit of one train or campaign (s)"
    )
    executor: ExecutorKind = Field(ExecutorKind.LOCAL, description="where jobs run: local | ray")
    ray_address: str | None = Field(None, description="Ray cluster HOST:PORT; None starts a private one")
    max_wall_time_s: float | None = Field(
        None, gt=0.0, description="this invocation launches no job after this (s); rerun to continue"
    )

    @field_validator("conditions")
    @classmethod
    def _check_conditions(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(v)) != len(v):
            raise ValueError(f"duplicate condition in {list(v)}")
        return v

    @model_validator(mode="after")
    def _check(self) -> ExperimentConfig:
        if self.validation_seed == self.study_seed:
            raise ValueError(
                f"validation_seed and study_seed must differ (both {self.study_seed}): "
                "the validation starts must be disjoint from the study's"
            )
        if self.day_condition not in self.conditions:
            raise ValueError(f"day_condition {self.day_condition!r} is not one of {list(self.conditions)}")
        try:
            study_config(self)  # the study these settings make must itself be valid
        except ValidationError as exc:
            raise ValueError(format_validation_error(exc, "the implied study")) from None
        return self


def load_experiment_config(
    path: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> ExperimentConfig:
    return load_config(ExperimentConfig, path if path is not None else DEFAULT_EXPERIMENT_CONFIG, overrides)


def experiment_from_json(data: dict[str, Any], source: str) -> ExperimentConfig:
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None


def reconcile_experiment(
    stored: ExperimentConfig, requested: dict[str, Any], source: str
) -> ExperimentConfig:
    """``stored`` with the requested (dotted) values; any change outside ``RESUMABLE_FIELDS`` is refused."""
    stored_json = stored.model_dump(mode="json")
    changed: dict[str, Any] = {}
    for key, value in requested.items():
        node: Any = stored_json
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        new = json.loads(json.dumps(value, default=str))
        if node == new:
            continue
        if key not in RESUMABLE_FIELDS:
            raise ConfigError(
                f"{source}: field '{key}' is fixed for this experiment (stored {node!r}, requested {new!r}); "
                f"only {sorted(RESUMABLE_FIELDS)} may change on resume"
                + (
                    "; this one can be migrated: python -m bo_service migrate"
                    if key.startswith("acquisition.")
                    else ""
                )
            )
        changed[key] = value
    if not changed:
        return stored
    return experiment_from_json({**stored_json, **changed}, source)


def _landing(cfg: ExperimentConfig, init_model: str) -> dict[str, Any]:
    return {
        "data": cfg.data,
        "init_model": init_model,
        "command": list(cfg.command),
        "train_extra_args": list(cfg.train_extra_args),
        "campaign_extra_args": list(cfg.campaign_extra_args),
        "step_timeout_s": cfg.step_timeout_s,
    }


def study_config(cfg: ExperimentConfig, max_wall_time_s: float | None = None) -> StudyConfig:
    """The paper's 2-D GP-UCB study: worst case over the conditions, one job at a time, no own baseline."""
    return StudyConfig.model_validate(
        {
            "seed": cfg.study_seed,
            "conditions": list(cfg.conditions),
            "objective": cfg.objective,
            "aggregate": "worst",
            "bounds": cfg.bounds,
            "init_points": cfg.init_points,
            "iterations": cfg.iterations,
            "kappa": cfg.kappa,
            "trials": cfg.study_trials,
            "workers": 1,
            "executor": cfg.executor,
            "ray_address": cfg.ray_address,
            "max_wall_time_s": max_wall_time_s,
            "baseline": False,
            "baseline_params": cfg.baseline_params,
            "stop": cfg.stop.model_dump(),
            "acquisition": cfg.acquisition.model_dump(),
            "gp": cfg.gp.model_dump(),
            "landing": _landing(cfg, cfg.model),
            "synthetic": cfg.synthetic.model_dump(),
            "analysis": cfg.analysis.model_dump(),
        }
    )


def campaign_config(
    cfg: ExperimentConfig, condition: str, model: str | None, params: dict[str, float] | None
) -> StudyConfig:
    """A baseline/validation job as a BO baseline job: ``model`` (landing) or ``params`` (synthetic) flown
    under ``condition`` with the validation seed and trial count, nothing trained."""
    base = study_config(cfg).model_dump(mode="json")
    base.update(
        seed=cfg.validation_seed,
        conditions=[condition],
        trials=cfg.validation_trials,
        baseline_params=params if params is not None else dict(cfg.baseline_params),
        landing=_landing(cfg, model if model is not None else cfg.model),
    )
    return StudyConfig.model_validate(base)
