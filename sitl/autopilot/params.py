"""The autopilot parameters that the autopilot really uses, declared PX4-style.

Each parameter has a PX4 name, a default, a range, a unit and a description; ``ParamStore.set`` refuses
unknown names and out-of-range values, and a change takes effect on the next control tick because the
autopilot reads the store every tick. The MAVLink parameter protocol (``sitl.mavlink``) serves this
table. Defaults follow PX4 multicopter defaults except where an eVTOL of 2.6 t needs otherwise (noted).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum


class ParamType(IntEnum):
    """MAV_PARAM_TYPE values used here."""

    INT32 = 6
    REAL32 = 9


class OffboardLossAction(IntEnum):
    """COM_OBL_RC_ACT values implemented (PX4 numbering). 0 is PX4's default (position mode); with no RC
    connected, position mode holds position, so 0 and 5 behave the same here."""

    POSITION = 0
    LAND = 4
    HOLD = 5


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    lo: float
    hi: float
    unit: str
    description: str
    type: ParamType = ParamType.REAL32
    allowed: tuple[int, ...] | None = None  # for enum-valued INT32 parameters


PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "s", "Offboard setpoint loss time before the failsafe"),
    ParamSpec(
        "COM_OBL_RC_ACT",
        0,
        0,
        5,
        "",
        "Offboard loss action: 0 position (hold), 4 land, 5 hold",
        ParamType.INT32,
        allowed=tuple(int(a) for a in OffboardLossAction),
    ),
    ParamSpec("COM_DISARM_LAND", 2.0, -1.0, 20.0, "s", "Auto-disarm delay after landing (<0: off)"),
    ParamSpec(
        "COM_DISARM_PRFLT", 10.0, -1.0, 60.0, "s", "Auto-disarm after arming without takeoff (<0: off)"
    ),
    ParamSpec(
        "MIS_TAKEOFF_ALT", 10.0, 1.0, 200.0, "m", "Takeoff altitude above home (PX4 2.5 m; eVTOL 10 m)"
    ),
    ParamSpec("MPC_TKO_SPEED", 1.5, 0.5, 5.0, "m/s", "Takeoff climb speed"),
    ParamSpec("MPC_XY_VEL_MAX", 12.0, 0.5, 40.0, "m/s", "Maximum horizontal velocity"),
    ParamSpec("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "m/s", "Maximum climb rate"),
    ParamSpec("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "m/s", "Maximum descent rate"),
    ParamSpec("MPC_LAND_SPEED", 0.7, 0.2, 2.0, "m/s", "Landing descent speed below MPC_LAND_ALT2"),
    ParamSpec("MPC_LAND_ALT1", 10.0, 0.0, 122.0, "m", "Above this height land descends at MPC_Z_VEL_MAX_DN"),
    ParamSpec("MPC_LAND_ALT2", 5.0, 0.0, 122.0, "m", "Below this height land descends at MPC_LAND_SPEED"),
    ParamSpec("MPC_YAWRAUTO_MAX", 45.0, 5.0, 360.0, "deg/s", "Maximum yaw rate (auto and offboard)"),
    ParamSpec("MPC_XY_P", 0.95, 0.0, 2.0, "1/s", "Offboard position-setpoint gain (error to velocity)"),
    ParamSpec(
        "MPC_ACC_HOR",
        3.0,
        0.5,
        10.0,
        "m/s^2",
        "Horizontal acceleration; position setpoints brake at half of it",
    ),
    ParamSpec("LNDMC_Z_VEL_MAX", 0.25, 0.05, 2.0, "m/s", "Land detector: maximum vertical speed"),
    ParamSpec("LNDMC_XY_VEL_MAX", 1.5, 0.1, 5.0, "m/s", "Land detector: maximum horizontal speed"),
    ParamSpec("LNDMC_ROT_MAX", 20.0, 1.0, 90.0, "deg/s", "Land detector: maximum rotation rate"),
    ParamSpec("LNDMC_TRIG_TIME", 1.0, 0.1, 10.0, "s", "Land detector: time the conditions must hold"),
    # PX4 behaviours a ground station must cope with (sitl/autopilot/health.py); off by default here
    ParamSpec(
        "COM_OBC_LOSS_T",
        -1.0,
        -1.0,
        60.0,
        "s",
        "Onboard (mission computer) link loss time: after it, arming is refused until the link is back "
        "(<0: off; PX4 5 s)",
    ),  # fmt: skip
    ParamSpec(
        "SIM_DISARM_HLTH",
        0.0,
        0.0,
        120.0,
        "s",
        "SITL only: after an auto-disarm, arming is temporarily rejected this long (PX4's health checks settling)",
    ),  # fmt: skip
    ParamSpec(
        "SIM_Z_DRIFT",
        0.0,
        -1.0,
        1.0,
        "m/s",
        "SITL only: drift of the reported altitude estimate while airborne (local z grows by this per second)",
    ),  # fmt: skip
)

SPECS: dict[str, ParamSpec] = {p.name: p for p in PARAMS}


class ParamError(ValueError):
    """A parameter set that is refused; the message names the parameter and the allowed range."""


class ParamStore:
    """Current parameter values, in the declaration order (the order of the MAVLink index)."""

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self._values = {p.name: float(p.default) for p in PARAMS}
        for name, value in (overrides or {}).items():
            self.set(name, value)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def names(self) -> list[str]:
        return list(self._values)

    def index(self, name: str) -> int:
        return self.names().index(name)

    def spec(self, name: str) -> ParamSpec:
        if name not in SPECS:
            raise ParamError(f"unknown parameter {name!r}")
        return SPECS[name]

    def set(self, name: str, value: float) -> float:
        """Validate and store ``value``; returns the stored value. Raises ParamError naming the field."""
        spec = self.spec(name)
        value = float(value)
        if not math.isfinite(value) or not spec.lo <= value <= spec.hi:
            raise ParamError(f"parameter {name}={value} outside [{spec.lo}, {spec.hi}] {spec.unit}")
        bad_int = value != int(value) or (spec.allowed is not None and int(value) not in spec.allowed)
        if spec.type is ParamType.INT32 and bad_int:
            raise ParamError(f"parameter {name}={value} not one of {spec.allowed}")
        self._values[name] = value
        return value

    def as_dict(self) -> dict[str, float]:
        return dict(self._values)
