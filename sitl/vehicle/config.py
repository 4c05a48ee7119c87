"""Validated, frozen config of the vehicle model and its baseline controller (``configs/vehicle.yaml``).

Only what an engineer tunes lives here (actuator dynamics, landing gear, wind, controller weights and
limits, the gain-schedule grid). GUAM's published airframe figures are fixed in ``params.py``.
Every field has a default, bounds and a unit; unknown keys and out-of-range values are refused by
``msgs.config.load_config`` with a message naming the field.
"""

from __future__ import annotations

import math
from enum import StrEnum
from pathlib import Path
from typing import Any

from pydantic import Field, model_validator

from msgs.config import FrozenConfig, load_config

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parents[2] / "configs" / "vehicle.yaml"


class Integrator(StrEnum):
    RK4 = "rk4"  # classic fourth order: 4 load evaluations per step
    RK2 = "rk2"  # Heun: 2 evaluations, for fast batched analyses


class ActuatorConfig(FrozenConfig):
    rotor_time_constant_s: float = Field(0.08, gt=0.005, le=1.0, description="first-order rotor-speed lag, s")
    rotor_speed_max_rad_s: float = Field(350.0, gt=100.0, le=1000.0, description="rotor speed limit, rad/s")
    surface_bandwidth_rad_s: float = Field(
        20.0, gt=1.0, le=200.0, description="surface actuator bandwidth, rad/s"
    )
    surface_rate_max_rad_s: float = Field(100.0, gt=0.1, le=1000.0, description="surface rate limit, rad/s")
    surface_max_rad: float = Field(
        0.5236, gt=0.01, le=1.0, description="surface deflection limit (30 deg), rad"
    )


class GearConfig(FrozenConfig):
    height_m: float = Field(1.2, gt=0.1, le=5.0, description="gear contact points below the CG, m")
    half_track_m: float = Field(
        1.2, gt=0.1, le=5.0, description="lateral offset of the skids from the centreline, m"
    )
    half_base_m: float = Field(
        1.8, gt=0.1, le=6.0, description="fore/aft offset of the contact points from the CG, m"
    )
    stiffness_n_m: float = Field(3.0e5, gt=1e3, le=1e8, description="spring rate per contact point, N/m")
    damping_n_s_m: float = Field(2.0e4, ge=0.0, le=1e7, description="damper rate per contact point, N s/m")
    friction_coeff: float = Field(0.6, ge=0.0, le=2.0, description="Coulomb friction coefficient, -")
    friction_slip_m_s: float = Field(
        0.1, gt=1e-3, le=2.0, description="slip speed of the smoothed friction law, m/s"
    )
    penetration_tolerance_m: float = Field(
        0.1, gt=0.0, le=1.0, description="deepest allowed gear compression, m"
    )


class WindConfig(FrozenConfig):
    steady_ned_m_s: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="steady wind (NED, air moving toward), m/s"
    )
    turbulence_sigma_m_s: float = Field(
        0.0, ge=0.0, le=10.0, description="Dryden vertical gust intensity (0 = off), m/s"
    )
    min_length_scale_m: float = Field(
        10.0, gt=1.0, le=1000.0, description="floor of the Dryden length scales near ground, m"
    )

    @model_validator(mode="after")
    def _check_steady(self) -> WindConfig:
        if any(abs(w) > 30.0 for w in self.steady_ned_m_s):
            raise ValueError(
                f"steady_ned_m_s: each component must be within +-30 m/s, got {self.steady_ned_m_s}"
            )
        return self


class LimitsConfig(FrozenConfig):
    horizontal_speed_max_m_s: float = Field(
        40.0, gt=0.0, le=45.0, description="largest horizontal speed command, m/s"
    )
    climb_speed_max_m_s: float = Field(4.0, gt=0.0, le=10.0, description="largest climb command, m/s")
    descent_speed_max_m_s: float = Field(3.0, gt=0.0, le=10.0, description="largest descent command, m/s")
    horizontal_accel_max_m_s2: float = Field(
        2.0, gt=0.05, le=6.0, description="rate limit of the horizontal velocity command, m/s^2"
    )
    vertical_accel_max_m_s2: float = Field(
        2.0, gt=0.05, le=6.0, description="rate limit of the vertical velocity command, m/s^2"
    )
    tilt_max_rad: float = Field(
        0.35, gt=0.02, le=0.8, description="largest roll/pitch the controller may command, rad"
    )
    position_gain_1_s: float = Field(
        0.8, gt=0.0, le=5.0, description="position-hold gain (velocity per metre of error), 1/s"
    )
    yaw_rate_max_rad_s: float = Field(0.5, gt=0.0, le=3.0, description="largest yaw-rate command, rad/s")

    @model_validator(mode="after")
    def _check_tilt(self) -> LimitsConfig:
        # The tilt limit is enforced through the acceleration limit of the velocity demand.
        tilt_accel = 9.80665 * math.tan(self.tilt_max_rad)
        if self.horizontal_accel_max_m_s2 > tilt_accel:
            raise ValueError(
                f"horizontal_accel_max_m_s2 = {self.horizontal_accel_max_m_s2} exceeds what tilt_max_rad = "
                f"{self.tilt_max_rad} allows (g tan(tilt) = {tilt_accel:.2f} m/s^2)"
            )
        return self


class ControllerConfig(FrozenConfig):
    schedule_speeds_m_s: tuple[float, ...] = Field(
        (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0),
        description="forward-speed trim points of the gain schedule, m/s",
    )
    schedule_climb_m_s: tuple[float, ...] = Field(
        (-3.0, 0.0, 3.0), description="vertical-speed trim points (NED down +), m/s"
    )
    q_velocity: tuple[float, float, float] = Field(
        (1.0, 1.0, 4.0), description="LQR weight on heading-frame velocity error, (s/m)^2"
    )
    q_rate: tuple[float, float, float] = Field((4.0, 4.0, 4.0), description="LQR weight on body rates, s^2")
    q_attitude: tuple[float, float, float] = Field(
        (20.0, 20.0, 10.0), description="LQR weight on roll, pitch, yaw error, 1/rad^2"
    )
    q_integral: tuple[float, float, float, float] = Field(
        (0.01, 0.01, 1.0, 1.0),
        description="LQR weight on the velocity/yaw integrators, 1/(m^2), 1/(rad^2 s^2)",
    )
    r_rotor: float = Field(
        1.0e-4, gt=0.0, le=10.0, description="LQR weight on lift-rotor speed deviation, (s/rad)^2"
    )
    r_pusher: float = Field(
        1.0e-4, gt=0.0, le=10.0, description="LQR weight on pusher speed deviation, (s/rad)^2"
    )
    r_surface: float = Field(1.0, gt=0.0, le=1e4, description="LQR weight on surface deflection, 1/rad^2")
    integrator_limit: float = Field(
        20.0, gt=0.0, le=1e3, description="clip of each integrator state, m or rad s"
    )

    @model_validator(mode="after")
    def _check_grid(self) -> ControllerConfig:
        for name in ("schedule_speeds_m_s", "schedule_climb_m_s"):
            grid = getattr(self, name)
            if len(grid) < 1 or any(b <= a for a, b in zip(grid, grid[1:], strict=False)):
                raise ValueError(f"{name}: must be strictly increasing and non-empty, got {grid}")
        if self.schedule_speeds_m_s[0] != 0.0 or self.schedule_speeds_m_s[-1] > 45.0:
            raise ValueError(
                f"schedule_speeds_m_s: must start at 0 (hover) and end <= 45 m/s, got {self.schedule_speeds_m_s}"
            )
        if 0.0 not in self.schedule_climb_m_s or any(abs(v) > 8.0 for v in self.schedule_climb_m_s):
            raise ValueError(
                f"schedule_climb_m_s: must contain 0 and stay within +-8 m/s, got {self.schedule_climb_m_s}"
            )
        return self


class VehicleConfig(FrozenConfig):
    """The whole vehicle config: one section per subsystem."""

    dt_s: float = Field(0.005, gt=0.0, le=0.02, description="physics and controller step (200 Hz), s")
    integrator: Integrator = Field(Integrator.RK4, description="fixed-step Runge-Kutta scheme")
    home_altitude_msl_m: float = Field(
        0.0, ge=-400.0, le=5000.0, description="ISA altitude of the local origin, m"
    )
    actuators: ActuatorConfig = ActuatorConfig()
    gear: GearConfig = GearConfig()
    wind: WindConfig = WindConfig()
    limits: LimitsConfig = LimitsConfig()
    controller: ControllerConfig = ControllerConfig()


def load_vehicle_config(
    path: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> VehicleConfig:
    """Load ``configs/vehicle.yaml`` (or ``path``) with dotted ``overrides``; raises ConfigError naming the field."""
    return load_config(VehicleConfig, DEFAULT_CONFIG_PATH if path is None else path, overrides)
