"""The SITL process config (``configs/sitl.yaml``): links, clocks, scenario, telemetry rates, parameters.

Ports left ``null`` follow the instance (msgs.keys.instance_ports); the command line overrides any field.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import Field, field_validator

from msgs.config import FrozenConfig, load_config
from msgs.keys import MAX_INSTANCES
from msgs.lockstep import ClockMode
from sitl.autopilot import ParamError, ParamStore

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parents[2] / "configs" / "sitl.yaml"
Port = int | None


class StreamRates(FrozenConfig):
    """Telemetry rates per message, Hz (0 = off until SET_MESSAGE_INTERVAL asks). PX4-like defaults."""

    LOCAL_POSITION_NED: float = Field(30.0, ge=0.0, le=200.0, description="Hz")
    GLOBAL_POSITION_INT: float = Field(30.0, ge=0.0, le=200.0, description="Hz")
    ATTITUDE: float = Field(30.0, ge=0.0, le=200.0, description="Hz")
    ATTITUDE_QUATERNION: float = Field(30.0, ge=0.0, le=200.0, description="Hz")
    EXTENDED_SYS_STATE: float = Field(5.0, ge=0.0, le=200.0, description="Hz")
    SYS_STATUS: float = Field(5.0, ge=0.0, le=200.0, description="Hz")
    GPS_RAW_INT: float = Field(5.0, ge=0.0, le=200.0, description="Hz")
    ALTITUDE: float = Field(10.0, ge=0.0, le=200.0, description="Hz")
    BATTERY_STATUS: float = Field(1.0, ge=0.0, le=200.0, description="Hz")
    DISTANCE_SENSOR: float = Field(10.0, ge=0.0, le=200.0, description="Hz")
    HOME_POSITION: float = Field(0.5, ge=0.0, le=200.0, description="Hz")


class MavlinkConfig(FrozenConfig):
    bind_host: str = Field("127.0.0.1", description="local address of the autopilot's sockets")
    peer_host: str = Field("127.0.0.1", description="address the links send to")
    offboard_port: Port = Field(None, ge=1, le=65535, description="offboard-API peer port (null: 14540+N)")
    gcs_port: Port = Field(None, ge=1, le=65535, description="ground-station peer port (null: 14550+N)")
    local_offboard_port: int = Field(
        0, ge=0, le=65535, description="local port of the offboard link (0: any)"
    )
    local_gcs_port: int = Field(0, ge=0, le=65535, description="local port of the GCS link (0: any)")
    mav_type: int = Field(20, ge=0, le=50, description="HEARTBEAT type (20: VTOL quad-rotor)")
    gcs_signing_key_file: str | None = Field(
        None, description="MAVLink 2 signing key for the GCS link (null: off)"
    )
    rates_hz: StreamRates = StreamRates()


class ZenohConfig(FrozenConfig):
    port: Port = Field(None, ge=1, le=65535, description="listen port (null: 7447+N)")
    listen_host: str = Field("127.0.0.1", description="listen address")
    connect: tuple[str, ...] = Field((), description="extra endpoints to connect to (a router, say)")


class ClockConfig(FrozenConfig):
    mode: ClockMode = Field(ClockMode.REALTIME, description="realtime | lockstep")
    ack_timeout_s: float = Field(2.0, gt=0.0, le=60.0, description="lockstep: wall wait for a FrameAck, s")
    physics_steps_per_tick: int = Field(1, ge=1, le=20, description="200 Hz steps per autopilot tick")


class HomeConfig(FrozenConfig):
    lat_deg: float = Field(37.4125, ge=-89.0, le=89.0, description="home latitude, deg")
    lon_deg: float = Field(-121.9990, ge=-180.0, le=180.0, description="home longitude, deg")
    alt_amsl_m: float = Field(10.0, ge=-400.0, le=9000.0, description="home altitude AMSL, m")


class ScenarioConfig(FrozenConfig):
    start_ned_m: tuple[float, float, float] | None = Field(
        None, description="spawn hovering here relative to the pad (null: disarmed on the pad), m"
    )
    yaw_deg: float = Field(0.0, ge=-360.0, le=360.0, description="initial heading, deg")
    condition: str = Field("day", description="camera condition preset (configs/conditions/NAME.yaml)")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="one seed for wind, turbulence and the camera")
    camera: bool = Field(True, description="render and publish the camera")

    @field_validator("start_ned_m")
    @classmethod
    def _above_ground(cls, v: tuple[float, float, float] | None) -> tuple[float, float, float] | None:
        if v is not None and not (max(abs(v[0]), abs(v[1])) <= 5000.0 and -3000.0 <= v[2] <= -2.0):
            raise ValueError(f"start_ned_m {v}: need |N|,|E| <= 5000 m and -3000 <= D <= -2 m (above ground)")
        return v


class SitlConfig(FrozenConfig):
    instance: int = Field(0, ge=0, le=MAX_INSTANCES - 1, description="instance N (sysid N+1)")
    vehicle_config: str | None = Field(None, description="vehicle YAML (null: configs/vehicle.yaml)")
    camera_config: str | None = Field(None, description="camera YAML (null: the camera's default)")
    world_config: str | None = Field(None, description="world YAML (null: the world's default)")
    truth_rate_hz: float = Field(20.0, ge=1.0, le=200.0, description="sim/truth rate in sim time, Hz")
    stats_log_period_s: float = Field(
        10.0, gt=0.0, le=3600.0, description="link counters log period (wall), s"
    )
    mavlink: MavlinkConfig = MavlinkConfig()
    zenoh: ZenohConfig = ZenohConfig()
    clock: ClockConfig = ClockConfig()
    home: HomeConfig = HomeConfig()
    scenario: ScenarioConfig = ScenarioConfig()
    params: dict[str, float] = Field(
        default_factory=dict, description="autopilot parameter overrides (PX4 names)"
    )

    @field_validator("params")
    @classmethod
    def _params_known(cls, v: dict[str, float]) -> dict[str, float]:
        try:
            ParamStore(v)
        except ParamError as exc:
            raise ValueError(str(exc)) from None
        return v


def load_sitl_config(
    path: str | Path | None = DEFAULT_CONFIG_PATH, overrides: dict[str, Any] | None = None
) -> SitlConfig:
    return load_config(SitlConfig, path, overrides)
