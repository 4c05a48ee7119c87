"""The study settings: one validated, frozen config (``configs/study.yaml``), overridable from the CLI.

A study directory stores the resolved settings it was created with (``settings.json``). On resume those
stored settings are authoritative: a command-line value that would change what the optimiser suggests
(bounds, seed, kappa, workers = batch size, ...) is refused with a message naming the field; only the
budget and where jobs run (``iterations``, ``executor``, ``ray_address``, ``max_wall_time_s``) may change.
"""

from __future__ import annotations

import enum
import json
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, field_validator, model_validator

from msgs.config import ConfigError, FrozenConfig, format_validation_error, load_config

DEFAULT_STUDY_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "study.yaml"

# Fields a resumed study may change: they set the budget or the machines, never a suggestion.
RESUMABLE_FIELDS = frozenset({"iterations", "executor", "ray_address", "max_wall_time_s"})


class ObjectiveKind(enum.StrEnum):
    LANDING = "landing"
    SYNTHETIC = "synthetic"


class Aggregate(enum.StrEnum):
    """How per-condition success rates become one objective: their mean, or the worst (robust) one."""

    MEAN = "mean"
    WORST = "worst"


class ExecutorKind(enum.StrEnum):
    LOCAL = "local"
    RAY = "ray"


class SyntheticNoise(enum.StrEnum):
    NONE = "none"
    BINOMIAL = "binomial"  # success count ~ Binomial(trials, f(x)), seeded per evaluation and condition


class StopConfig(FrozenConfig):
    acq_gain_eps: float = Field(
        0.005,
        ge=0.0,
        description="stop when max UCB minus the best posterior mean at an observed point is below this "
        "(success-rate units)",
    )
    success_threshold: float = Field(
        1.0,
        ge=0.0,
        le=1.0,
        description="stop when a GP-UCB evaluation's objective (index >= init_points) reaches this "
        "(success rate); the initial random points are always evaluated, as in the paper's Algorithm 1",
    )


class AcquisitionConfig(FrozenConfig):
    """How the UCB maximum is searched for: where it may not go."""

    min_separation: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="never suggest a point closer than this to an observed (or batch-believed) one: Euclidean "
        "distance with each parameter scaled to its bounds. With common random numbers (one training seed, "
        "the same starts every evaluation) the objective is deterministic at a point, so a re-evaluation "
        "brings no information; 0 allows duplicates (a noisy objective may be worth sampling twice)",
    )
    from_index: int = Field(
        0,
        ge=0,
        description="first evaluation index whose suggestion obeys min_separation (a study migrated "
        "mid-way keeps the suggestions it already made: bo_service migrate)",
    )
    candidates: int = Field(
        4096, ge=16, le=1_000_000, description="seeded random candidates of the separated UCB search"
    )


class GPConfig(FrozenConfig):
    length_scale: float = Field(0.3, gt=0.0, description="initial Matern length scale (parameter units)")
    length_scale_min: float = Field(0.05, gt=0.0, description="lower bound of the fitted length scale")
    length_scale_max: float = Field(5.0, gt=0.0, description="upper bound of the fitted length scale")
    amplitude_min: float = Field(
        0.01, gt=0.0, description="lower bound of the signal variance, relative to the targets' variance"
    )
    amplitude_max: float = Field(10.0, gt=0.0, description="upper bound of the relative signal variance")
    nu: float = Field(2.5, description="Matern smoothness (0.5, 1.5, 2.5 or inf)")
    noise_var_min: float = Field(
        1e-4, gt=0.0, description="floor of the per-observation noise variance (objective units squared)"
    )
    n_restarts: int = Field(5, ge=0, le=50, description="GP hyper-parameter optimiser restarts")

    @model_validator(mode="after")
    def _check_bounds(self) -> GPConfig:
        if not self.length_scale_min <= self.length_scale <= self.length_scale_max:
            raise ValueError("need length_scale_min <= length_scale <= length_scale_max")
        return self


class LandingConfig(FrozenConfig):
    data: str = Field("data/synth", description="dataset directory passed to 'groundstation train --data'")
    init_model: str = Field("models/helipad.pt", description="base checkpoint fine-tuned by every job")
    command: tuple[str, ...] = Field(
        ("{python}", "-m", "groundstation"),
        min_length=1,
        description="ground-station command prefix; {python} is this interpreter",
    )
    train_extra_args: tuple[str, ...] = Field(
        ("--no-progress",), description="extra arguments appended to 'train' (e.g. --epochs 3)"
    )
    campaign_extra_args: tuple[str, ...] = Field(
        ("--no-progress",), description="extra arguments appended to 'campaign' (e.g. --workers 2)"
    )
    step_timeout_s: float = Field(7200.0, gt=0.0, description="wall-clock limit of one train or campaign (s)")


class SyntheticConfig(FrozenConfig):
    """A smooth bump with a known optimum; each condition has its own peak height, same location."""

    optimum: dict[str, float] = Field(
        default_factory=lambda: {"scale": 0.77, "brightness": 0.66},
        description="location of the maximum (parameter units)",
    )
    width: float = Field(0.25, gt=0.0, description="Gaussian width of the bump (parameter units)")
    floor: float = Field(0.1, ge=0.0, le=1.0, description="success rate far from the optimum")
    peak: dict[str, float] = Field(
        default_factory=lambda: {"day": 0.9, "night": 0.8, "rain": 0.7},
        description="success rate at the optimum per condition (others: 0.8)",
    )
    noise: SyntheticNoise = Field(SyntheticNoise.NONE, description="none | binomial")
    delay_s: float = Field(0.0, ge=0.0, le=600.0, description="sleep per evaluation, to emulate a job (s)")


class AnalysisConfig(FrozenConfig):
    region_threshold: float = Field(
        0.6, ge=0.0, le=1.0, description="posterior-mean success every condition must exceed"
    )
    grid_n: int = Field(41, ge=5, le=400, description="grid points per axis of contour plots")


class StudyConfig(FrozenConfig):
    seed: int = Field(0, ge=0, description="the one seed: initial points, GP fits, campaigns, training")
    conditions: tuple[str, ...] = Field(("day",), min_length=1, description="campaign conditions")
    objective: ObjectiveKind = Field(ObjectiveKind.SYNTHETIC, description="landing | synthetic")
    aggregate: Aggregate = Field(Aggregate.MEAN, description="mean | worst over conditions")
    bounds: dict[str, tuple[float, float]] = Field(
        default_factory=lambda: {"scale": (0.0, 1.0), "brightness": (0.0, 1.0)},
        description="decision variables: name -> (low, high); names become train flags --<name>",
    )
    init_points: int = Field(5, ge=1, le=1000, description="seeded random points before the GP")
    iterations: int = Field(30, ge=0, le=10_000, description="GP-UCB evaluations after the initial points")
    kappa: float = Field(2.576, ge=0.0, description="UCB exploration weight")
    trials: int = Field(10, ge=1, le=10_000, description="landing trials per condition per evaluation")
    workers: int = Field(1, ge=1, le=256, description="concurrent jobs = suggestions per batch")
    executor: ExecutorKind = Field(ExecutorKind.LOCAL, description="local | ray")
    ray_address: str | None = Field(None, description="Ray cluster address; None starts a local Ray")
    max_wall_time_s: float | None = Field(None, gt=0.0, description="stop launching batches after this (s)")
    baseline: bool = Field(True, description="also evaluate the base model (landing) / baseline_params")
    baseline_params: dict[str, float] = Field(
        default_factory=lambda: {"scale": 0.0, "brightness": 0.0},
        description="synthetic objective only: where the 'baseline' is evaluated",
    )
    stop: StopConfig = Field(default_factory=StopConfig)
    acquisition: AcquisitionConfig = Field(default_factory=AcquisitionConfig)
    gp: GPConfig = Field(default_factory=GPConfig)
    landing: LandingConfig = Field(default_factory=LandingConfig)
    synthetic: SyntheticConfig = Field(default_factory=SyntheticConfig)
    analysis: AnalysisConfig = Field(default_factory=AnalysisConfig)

    @field_validator("conditions")
    @classmethod
    def _check_conditions(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        for name in v:
            if not name or not all(ch.isalnum() or ch in "_-+" for ch in name):
                raise ValueError(f"condition name {name!r} must be letters, digits, '_', '-' or '+'")
        if len(set(v)) != len(v):
            raise ValueError(f"duplicate condition in {list(v)}")
        return v

    @field_validator("bounds")
    @classmethod
    def _check_bounds(cls, v: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        if not v:
            raise ValueError("at least one decision variable is needed")
        for name, (lo, hi) in v.items():
            if not name.isidentifier():
                raise ValueError(f"parameter name {name!r} must be an identifier")
            if not lo < hi:
                raise ValueError(f"parameter {name!r}: need low < high, got ({lo}, {hi})")
        return v

    @model_validator(mode="after")
    def _check_consistency(self) -> StudyConfig:
        names = set(self.bounds)
        if self.objective is ObjectiveKind.SYNTHETIC and set(self.synthetic.optimum) != names:
            raise ValueError(
                f"synthetic.optimum keys {sorted(self.synthetic.optimum)} != bounds {sorted(names)}"
            )
        if self.baseline and self.objective is ObjectiveKind.SYNTHETIC and set(self.baseline_params) != names:
            raise ValueError(f"baseline_params keys {sorted(self.baseline_params)} != bounds {sorted(names)}")
        return self

    @property
    def budget(self) -> int:
        """Total evaluations allowed: initial random points plus GP-UCB iterations."""
        return self.init_points + self.iterations


def load_study_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> StudyConfig:
    """``configs/study.yaml`` (or ``path``) with dotted ``overrides`` (None values ignored)."""
    return load_config(StudyConfig, path if path is not None else DEFAULT_STUDY_CONFIG, overrides)


def settings_to_json(cfg: StudyConfig) -> dict[str, Any]:
    return cfg.model_dump(mode="json")


def settings_from_json(data: dict[str, Any], source: str) -> StudyConfig:
    try:
        return StudyConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, source)) from None


def reconcile(stored: StudyConfig, requested: dict[str, Any], source: str) -> StudyConfig:
    """Apply CLI ``requested`` (dotted, non-None) to a stored study; refuse changes that alter suggestions."""
    stored_json = settings_to_json(stored)
    changed: dict[str, Any] = {}
    for key, value in requested.items():
        if value is None:
            continue
        node: Any = stored_json
        for part in key.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        new = json.loads(json.dumps(value, default=str))
        if isinstance(new, list | tuple):
            new = list(new)
        if node == new:
            continue
        if key not in RESUMABLE_FIELDS:
            raise ConfigError(
                f"{source}: field '{key}' is fixed for this study (stored {node!r}, requested {new!r}); "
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
    data = stored.model_dump()
    for key, value in changed.items():
        data[key] = value
    return settings_from_json(json.loads(json.dumps(data, default=str)), source)
