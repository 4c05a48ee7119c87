"""Telemetry messages built from one vehicle/autopilot snapshot, and their per-link stream schedule.

Rates are per message (Hz, in the clock's time: sim time in lockstep); SET_MESSAGE_INTERVAL changes them
per link. GPS/global position are a flat-earth projection of local NED around the configured home, which
is exact enough over the few hundred metres a landing covers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from sitl.autopilot import FlightMode, LandedState

EARTH_RADIUS_M = 6378137.0
UINT16_MAX = 65535
INT16_MAX = 32767

# Sensors reported present, enabled and healthy (MAVSDK reads gyro/accel/mag calibration, local and
# global position from these); PREARM_CHECK in health is MAVSDK's "armable".
SENSOR_BITS = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink2.MAV_SYS_STATUS_SENSOR_LASER_POSITION
    | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | mavlink2.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | mavlink2.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | mavlink2.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink2.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink2.MAV_SYS_STATUS_GEOFENCE  # PX4 reports its geofence component (no breach: healthy)
)
PREARM_CHECK_BIT = 0x10000000
RANGEFINDER_MAX_M = 150.0
RANGEFINDER_MIN_M = 0.1


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True)
class Snapshot:
    """Everything telemetry needs at one instant (local NED, SI)."""

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    quat_wxyz: np.ndarray
    euler_rad: np.ndarray
    omega_body_rad_s: np.ndarray
    height_agl_m: float
    armed: bool
    mode: FlightMode
    landed_state: LandedState


def ned_to_global(home: Home, pos_ned_m: np.ndarray) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED point, flat-earth around home."""
    lat = home.lat_deg + math.degrees(float(pos_ned_m[0]) / EARTH_RADIUS_M)
    lon = home.lon_deg + math.degrees(
        float(pos_ned_m[1]) / (EARTH_RADIUS_M * math.cos(math.radians(home.lat_deg)))
    )
    return lat, lon, home.alt_amsl_m - float(pos_ned_m[2])


def heartbeat(
    mav: mavlink2.MAVLink, mav_type: int, armed: bool, mode: FlightMode
) -> mavlink2.MAVLink_message:
    base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    state = mavlink2.MAV_STATE_ACTIVE if armed else mavlink2.MAV_STATE_STANDBY
    return mav.heartbeat_encode(mav_type, mavlink2.MAV_AUTOPILOT_PX4, base, mode.custom_mode, state)


def home_position(mav: mavlink2.MAVLink, home: Home, t_s: float) -> mavlink2.MAVLink_message:
    return mav.home_position_encode(
        int(home.lat_deg * 1e7), int(home.lon_deg * 1e7), int(home.alt_amsl_m * 1000), 0.0, 0.0, 0.0,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, time_usec=round(t_s * 1e6),
    )  # fmt: skip


def sys_status(mav: mavlink2.MAVLink, prearm_ok: bool) -> mavlink2.MAVLink_message:
    """Sensors present, enabled, healthy; the pre-arm bit (present and enabled) healthy iff ``prearm_ok``."""
    present = SENSOR_BITS | PREARM_CHECK_BIT
    health = SENSOR_BITS | (PREARM_CHECK_BIT if prearm_ok else 0)
    return mav.sys_status_encode(present, present, health, 250, 25000, -1, 100, 0, 0, 0, 0, 0, 0)


def _cdeg(yaw_rad: float) -> int:
    return int(round(math.degrees(yaw_rad) % 360.0 * 100)) % 36000


def build(name: str, mav: mavlink2.MAVLink, s: Snapshot, home: Home) -> mavlink2.MAVLink_message:
    """The telemetry message ``name`` for snapshot ``s``."""
    ms, us = round(s.t_s * 1000), round(s.t_s * 1e6)  # rounded: int() would stamp 32.3 s as 32299 ms
    p, v, e, w = s.pos_ned_m, s.vel_ned_m_s, s.euler_rad, s.omega_body_rad_s
    lat, lon, alt = ned_to_global(home, p)
    if name == "LOCAL_POSITION_NED":
        return mav.local_position_ned_encode(ms, *map(float, p), *map(float, v))
    if name == "GLOBAL_POSITION_INT":
        vel_cm = [int(round(x * 100)) for x in v]
        return mav.global_position_int_encode(
            ms,
            int(lat * 1e7),
            int(lon * 1e7),
            int(alt * 1000),
            int(-p[2] * 1000),
            *vel_cm,
            _cdeg(float(e[2])),
        )
    if name == "ATTITUDE":
        return mav.attitude_encode(ms, *map(float, e), *map(float, w))
    if name == "ATTITUDE_QUATERNION":
        return mav.attitude_quaternion_encode(ms, *map(float, s.quat_wxyz), *map(float, w))
    if name == "EXTENDED_SYS_STATE":
        return mav.extended_sys_state_encode(mavlink2.MAV_VTOL_STATE_MC, int(s.landed_state))
    if name == "SYS_STATUS":
        return sys_status(mav, prearm_ok=True)
    if name == "GPS_RAW_INT":
        ground_speed_cm = int(round(math.hypot(v[0], v[1]) * 100))
        cog = _cdeg(math.atan2(v[1], v[0])) if ground_speed_cm > 0 else UINT16_MAX
        return mav.gps_raw_int_encode(
            us, 3, int(lat * 1e7), int(lon * 1e7), int(alt * 1000), 80, 120, ground_speed_cm, cog, 14
        )
    if name == "ALTITUDE":
        rel = -float(p[2])
        return mav.altitude_encode(us, alt, alt, rel, rel, float(s.height_agl_m), float(s.height_agl_m))
    if name == "BATTERY_STATUS":
        return mav.battery_status_encode(0, 0, 1, INT16_MAX, [25000] + [UINT16_MAX] * 9, -1, -1, -1, 100)
    if name == "DISTANCE_SENSOR":
        d = float(np.clip(s.height_agl_m, RANGEFINDER_MIN_M, RANGEFINDER_MAX_M))
        return mav.distance_sensor_encode(
            ms, int(RANGEFINDER_MIN_M * 100), int(RANGEFINDER_MAX_M * 100), int(round(d * 100)), 0, 0,
            mavlink2.MAV_SENSOR_ROTATION_PITCH_270, 0,
        )  # fmt: skip
    if name == "HOME_POSITION":
        return home_position(mav, home, s.t_s)
    raise KeyError(f"no telemetry builder for {name!r}")


STREAM_IDS: dict[int, str] = {
    getattr(mavlink2, f"MAVLINK_MSG_ID_{n}"): n
    for n in (
        "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE", "ATTITUDE_QUATERNION", "EXTENDED_SYS_STATE",
        "SYS_STATUS", "GPS_RAW_INT", "ALTITUDE", "BATTERY_STATUS", "DISTANCE_SENSOR", "HOME_POSITION",
    )
}  # fmt: skip


class StreamSchedule:
    """Next-due times per message on one link. ``due(t_s)`` returns the names to send now."""

    def __init__(self, rates_hz: dict[str, float]) -> None:
        self.interval_s = {n: (1.0 / r if r > 0 else math.inf) for n, r in rates_hz.items()}
        self._next_s = dict.fromkeys(rates_hz, 0.0)

    def set_interval(self, name: str, interval_s: float) -> None:
        """interval_s <= 0 disables (MAVLink: -1 disable; 0 default handled by the caller)."""
        self.interval_s[name] = interval_s if interval_s > 0 else math.inf
        self._next_s[name] = 0.0

    def rewind(self) -> None:
        """After a reset the clock jumps back: resend everything from now."""
        self._next_s = dict.fromkeys(self._next_s, 0.0)

    def due(self, t_s: float) -> list[str]:
        out = []
        for name, nxt in self._next_s.items():
            iv = self.interval_s[name]
            if math.isfinite(iv) and t_s + 1e-9 >= nxt:
                out.append(name)
                # keep the phase, but never fall behind by more than one interval
                self._next_s[name] = max(nxt + iv, t_s + 0.5 * iv) if nxt > 0 else t_s + iv
        return out
