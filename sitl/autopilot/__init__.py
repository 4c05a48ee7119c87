"""PX4-compatible autopilot logic: modes, arming, failsafes, land detector, parameters (pure, no I/O)."""

from sitl.autopilot.health import (
    ARM_DENIED_HEALTH,
    MISSION_COMPUTER_LOST,
    MISSION_COMPUTER_REGAINED,
    PreflightHealth,
)
from sitl.autopilot.land_detector import LandDetector, LandedState, VehicleView
from sitl.autopilot.mode_machine import OFF, Autopilot, ControlTarget, OffboardSetpoint, Result, SetpointKind
from sitl.autopilot.modes import FlightMode, decode_custom_mode, mode_from_px4
from sitl.autopilot.params import PARAMS, OffboardLossAction, ParamError, ParamStore, ParamType

__all__ = [
    "ARM_DENIED_HEALTH",
    "MISSION_COMPUTER_LOST",
    "MISSION_COMPUTER_REGAINED",
    "OFF",
    "PARAMS",
    "Autopilot",
    "ControlTarget",
    "FlightMode",
    "LandDetector",
    "LandedState",
    "OffboardLossAction",
    "OffboardSetpoint",
    "ParamError",
    "ParamStore",
    "ParamType",
    "PreflightHealth",
    "Result",
    "SetpointKind",
    "VehicleView",
    "decode_custom_mode",
    "mode_from_px4",
]
