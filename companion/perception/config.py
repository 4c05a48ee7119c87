"""Detector configuration: architecture and inference settings, carried inside every checkpoint.

A checkpoint holds this config, so ``load_detector`` rebuilds exactly the network that was trained; the
YAML file (``configs/detector.yaml``) only sets the defaults for a *new* model and the inference knobs.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator, model_validator

from msgs.config import FrozenConfig, load_config

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parents[2] / "configs" / "detector.yaml"
STRIDES_PX = (8, 16, 32)


class DetectorConfig(FrozenConfig):
    """Compact anchor-free detector: 5-stage CNN backbone, FPN neck, one head per stride (8, 16, 32)."""

    input_size_px: int = Field(
        192, ge=64, le=1024, description="square network input side, px (multiple of 32)"
    )
    widths: tuple[int, int, int, int, int] = Field(
        (16, 32, 48, 64, 96), description="channels of the 5 backbone stages (strides 2..32)"
    )
    neck_channels: int = Field(48, ge=8, le=512, description="channels of the FPN neck and heads")
    conf_threshold: float = Field(0.25, ge=0.0, le=1.0, description="detections below this score are dropped")
    nms_iou: float = Field(
        0.5, gt=0.0, le=1.0, description="IoU above which a lower-scored box is suppressed"
    )
    pre_nms_topk: int = Field(100, ge=1, le=10000, description="candidates kept before NMS")
    max_detections: int = Field(10, ge=1, le=1000, description="detections returned per image")
    num_threads: int = Field(2, ge=1, le=64, description="torch intra-op threads used for inference")
    ensemble_iou: float = Field(0.5, gt=0.0, le=1.0, description="IoU grouping member boxes of one object")
    low_light_below: float = Field(
        0.25,
        ge=0.0,
        lt=1.0,
        description="frames darker than this mean brightness (0-1) are gamma-lifted first; 0 = off",
    )
    low_light_target: float = Field(
        0.45, gt=0.0, lt=1.0, description="mean brightness the low-light gamma aims for"
    )

    @field_validator("input_size_px")
    @classmethod
    def _multiple_of_32(cls, v: int) -> int:
        if v % 32:
            raise ValueError(f"must be a multiple of 32 (the coarsest stride), got {v}")
        return v

    @model_validator(mode="after")
    def _low_light_order(self) -> DetectorConfig:
        if self.low_light_below > 0.0 and self.low_light_below >= self.low_light_target:
            raise ValueError(
                f"low_light_below ({self.low_light_below}) must be below low_light_target ({self.low_light_target})"
            )
        return self

    @field_validator("widths")
    @classmethod
    def _positive_widths(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if any(w < 4 or w > 1024 for w in v):
            raise ValueError(f"every width must be in [4, 1024], got {v}")
        return v


def load_detector_config(
    path: str | Path | None = DEFAULT_CONFIG_PATH, overrides: dict | None = None
) -> DetectorConfig:
    """Load ``configs/detector.yaml`` (or ``path``; None for built-in defaults) with dotted overrides."""
    return load_config(DetectorConfig, path, overrides)
