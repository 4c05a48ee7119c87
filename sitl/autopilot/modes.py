"""PX4 flight modes and their MAVLink ``custom_mode`` encoding: ``(main << 16) | (sub << 24)``."""

from __future__ import annotations

from enum import Enum, IntEnum


class PX4Main(IntEnum):
    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7


class PX4AutoSub(IntEnum):
    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6


class FlightMode(Enum):
    """The modes this autopilot flies, valued by their PX4 (main, sub) pair. LOITER is MAVSDK's "Hold"."""

    POSCTL = (PX4Main.POSCTL, 0)
    READY = (PX4Main.AUTO, PX4AutoSub.READY)
    TAKEOFF = (PX4Main.AUTO, PX4AutoSub.TAKEOFF)
    HOLD = (PX4Main.AUTO, PX4AutoSub.LOITER)
    LAND = (PX4Main.AUTO, PX4AutoSub.LAND)
    OFFBOARD = (PX4Main.OFFBOARD, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (int(main) << 16) | (int(sub) << 24)

    @property
    def label(self) -> str:
        return self.name.lower()


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) from a PX4 custom_mode word."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def mode_from_px4(main: int, sub: int) -> FlightMode | None:
    """The implemented mode for a (main, sub) request, or None when it is not one we fly.

    PX4 treats AUTO with sub 0 as AUTO.LOITER in a DO_SET_MODE; POSCTL/OFFBOARD ignore the sub mode.
    """
    if main in (PX4Main.POSCTL, PX4Main.OFFBOARD):
        sub = 0
    elif main == PX4Main.AUTO and sub == 0:
        sub = PX4AutoSub.LOITER
    for mode in FlightMode:
        if (int(mode.value[0]), int(mode.value[1])) == (main, sub):
            return mode
    return None
