"""Camera (``configs/camera.yaml``) and condition (``configs/conditions/*.yaml``) configuration.

Radiance units: 1.0 is a white surface in full sun. The sensor turns radiance into a pixel value
``v = L * (t_exp / exposure_ref_s) * gain`` (1.0 = full scale) and adds noise
``sigma = sqrt(gain * v / full_well + (gain * read_noise)^2)``: the longer exposures and higher gains
of night scenes blur with motion and grow noisy, as a real sensor does.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path

from pydantic import Field, model_validator

from msgs.config import ConfigError, FrozenConfig, load_config

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CAMERA_CONFIG = REPO_ROOT / "configs" / "camera.yaml"
CONDITIONS_DIR = REPO_ROOT / "configs" / "conditions"


class Condition(StrEnum):
    """The shipped condition presets (each one a file ``configs/conditions/<name>.yaml``)."""

    DAY = "day"
    DUSK = "dusk"
    NIGHT = "night"
    RAIN = "rain"
    NIGHT_RAIN = "night_rain"
    FOG = "fog"


class SensorConfig(FrozenConfig):
    exposure_ref_s: float = Field(0.001, gt=0.0, le=1.0, description="exposure giving v = L at gain 1, s")
    exposure_min_s: float = Field(2e-5, gt=0.0, le=1.0, description="shortest exposure, s")
    exposure_max_s: float = Field(0.02, gt=0.0, le=1.0, description="longest exposure (auto-exposure), s")
    gain_max: float = Field(16.0, ge=1.0, le=256.0, description="highest analog gain (auto-exposure)")
    ae_target: float = Field(0.42, gt=0.0, lt=1.0, description="auto-exposure target mean pixel value")
    full_well: float = Field(2500.0, gt=0.0, description="photo-electrons at full scale (shot noise)")
    read_noise: float = Field(0.0025, ge=0.0, le=0.2, description="read noise at gain 1, full scale = 1")
    vignetting: float = Field(0.35, ge=0.0, le=1.0, description="brightness lost at the image corners")
    max_blur_px: int = Field(31, ge=1, le=101, description="longest motion-blur kernel, px")


ENCODINGS = ("jpeg", "png", "bgr8")  # the camera contract's encodings (msgs/camera.py)


class CameraConfig(FrozenConfig):
    """Pinhole camera looking down the body z axis (image top = nose), mounted under the vehicle."""

    width_px: int = Field(448, ge=16, le=4096, description="image width, px")
    height_px: int = Field(448, ge=16, le=4096, description="image height, px")
    fov_h_deg: float = Field(90.0, gt=10.0, lt=150.0, description="horizontal field of view, deg")
    rate_hz: float = Field(10.0, gt=0.0, le=120.0, description="frame rate, Hz (sim time)")
    mount_body_m: tuple[float, float, float] = Field((0.0, 0.0, 1.2), description="lens in body FRD, m")
    jpeg_quality: int = Field(88, ge=10, le=100, description="JPEG quality of the published frames")
    encoding: str = Field(
        "jpeg",
        description="jpeg, png or bgr8 (raw pixels: no compression artefacts and no codec cost; "
        "what lockstep campaigns use on loopback, where bandwidth costs nothing)",
    )
    sensor: SensorConfig = SensorConfig()

    @model_validator(mode="after")
    def _check(self) -> CameraConfig:
        if self.encoding not in ENCODINGS:
            raise ValueError(f"encoding must be one of {', '.join(ENCODINGS)}, got {self.encoding!r}")
        if self.sensor.exposure_min_s > self.sensor.exposure_max_s:
            raise ValueError("sensor.exposure_min_s must not exceed sensor.exposure_max_s")
        return self


class LightingConfig(FrozenConfig):
    sun: float = Field(1.0, ge=0.0, le=2.0, description="direct sun irradiance, 1 = full sun")
    sun_bgr: tuple[float, float, float] = Field((1.0, 1.0, 1.0), description="sun colour, BGR")
    sky: float = Field(0.25, ge=0.0, le=2.0, description="diffuse sky irradiance, relative")
    sky_bgr: tuple[float, float, float] = Field((1.0, 0.92, 0.85), description="sky colour, BGR")
    lamps: float = Field(0.0, ge=0.0, le=10.0, description="street and pad lamps (0 = off, 1 = nominal)")
    glow: float = Field(0.0, ge=0.0, le=1.0, description="radiance of lit skylights, relative")
    wet_albedo: float = Field(1.0, ge=0.2, le=1.0, description="albedo factor of wet ground (1 = dry)")


class WeatherConfig(FrozenConfig):
    visibility_m: float = Field(20000.0, ge=10.0, description="meteorological visibility (5% contrast), m")
    fog_bgr: tuple[float, float, float] = Field((0.9, 0.9, 0.88), description="airlight colour, BGR")
    fog_brightness: float = Field(1.0, ge=0.0, le=2.0, description="airlight relative to the sky irradiance")
    veil: float = Field(0.0, ge=0.0, le=0.9, description="contrast lost to scattering in rain (fraction)")
    rain_streaks: int = Field(0, ge=0, le=5000, description="rain streaks per frame")
    streak_brightness: float = Field(0.6, ge=0.0, le=5.0, description="streak brightness over the mean")
    lens_drops: int = Field(0, ge=0, le=200, description="water drops on the lens")
    drop_period_s: float = Field(4.0, gt=0.0, description="time between lens-drop patterns, s")


class ConditionConfig(FrozenConfig):
    """One lighting and weather preset (see ``configs/conditions/``)."""

    description: str = Field("", description="one line for people")
    lighting: LightingConfig = LightingConfig()
    weather: WeatherConfig = WeatherConfig()
    bloom_threshold: float = Field(0.95, ge=0.1, le=10.0, description="pixel value where glare starts")
    bloom_strength: float = Field(1.0, ge=0.0, le=10.0, description="glare energy kept")
    bloom_sigma_px: float = Field(3.0, ge=0.5, le=40.0, description="glare spread at 448 px width, px")
    light_glare: float = Field(1.0, ge=0.0, le=100.0, description="scale on the lamps' direct glare")


def load_camera_config(path: str | Path | None = None, overrides: dict | None = None) -> CameraConfig:
    return load_config(CameraConfig, DEFAULT_CAMERA_CONFIG if path is None else path, overrides)


def condition_path(name: str | Condition, conditions_dir: Path | None = None) -> Path:
    """The YAML file of condition ``name``; a clear error lists the ones that exist."""
    d = CONDITIONS_DIR if conditions_dir is None else conditions_dir
    p = d / f"{name}.yaml"
    if not p.is_file():
        have = sorted(q.stem for q in d.glob("*.yaml"))
        raise ConfigError(f"unknown condition {str(name)!r}: no {p}; available: {have}")
    return p


def load_condition(name: str | Condition, conditions_dir: Path | None = None) -> ConditionConfig:
    return load_config(ConditionConfig, condition_path(name, conditions_dir))
