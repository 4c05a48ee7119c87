"""``configs/external.yaml``: a landing against an external autopilot (links, positioning, scoring).

Ports left null follow the instance N like the SITL's: GCS link 14550+N (the autopilot sends there),
companion offboard link 14540+N, camera server Zenoh 7447+N. The camera server's pose port (where this
ground station forwards the GCS stream) defaults to 14560+N.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from companion.config import DEFAULT_MODEL
from groundstation.campaign.config import ScoringConfig, StartConfig
from msgs.config import ConfigError, FrozenConfig, load_config

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_EXTERNAL_CONFIG = REPO_ROOT / "configs" / "external.yaml"
POSE_BASE_PORT = 14560


class PositioningConfig(FrozenConfig):
    """Take off and fly to the start point before the landing (a real vehicle cannot be teleported)."""

    takeoff_height_m: float = Field(5.0, ge=1.0, le=100.0, description="NAV_TAKEOFF height above home, m")
    setpoint_rate_hz: float = Field(10.0, ge=2.0, le=50.0, description="offboard velocity setpoint rate, Hz")
    gain_1_s: float = Field(0.4, gt=0.0, le=5.0, description="velocity per metre of position error, 1/s")
    max_speed_xy_m_s: float = Field(3.0, gt=0.0, le=20.0, description="horizontal speed limit, m/s")
    max_speed_z_m_s: float = Field(2.0, gt=0.0, le=10.0, description="vertical speed limit, m/s")
    arrive_tol_m: float = Field(
        1.0, gt=0.0, le=20.0, description="distance from the start counted as there, m"
    )
    settle_speed_m_s: float = Field(0.3, gt=0.0, le=5.0, description="speed below which it has settled, m/s")
    settle_s: float = Field(2.0, ge=0.0, le=60.0, description="time within tolerance before the hand-over, s")
    timeout_s: float = Field(
        180.0, gt=0.0, le=3600.0, description="wall time limit of take-off + positioning, s"
    )


class ReadinessConfig(FrozenConfig):
    """Before arming, wait (bounded) as a ground station does until the autopilot says it is ready; retry a
    temporarily rejected command with backoff inside that bound."""

    timeout_s: float = Field(
        60.0, gt=0.0, le=3600.0, description="wall limit of the wait for readiness and of retries, s"
    )
    heartbeat_timeout_s: float = Field(
        3.0, gt=0.0, le=60.0, description="a heartbeat older than this is a lost link, s"
    )
    position_timeout_s: float = Field(
        2.0, gt=0.0, le=60.0, description="local/global position older than this counts as invalid, s"
    )
    require_companion: bool = Field(
        True, description="the companion's MAVLink link must be up (its status says so)"
    )
    rest_s: float = Field(
        1.0, ge=0.0, le=30.0, description="at rest on the ground this long before the ground z is read, s"
    )
    rest_speed_m_s: float = Field(
        0.2, gt=0.0, le=5.0, description="speed below which the vehicle is at rest, m/s"
    )
    retry_initial_s: float = Field(
        0.5, gt=0.0, le=60.0, description="first backoff after a temporary rejection, s"
    )
    retry_max_s: float = Field(4.0, gt=0.0, le=120.0, description="backoff ceiling (doubles up to it), s")
    baro_rate_hz: float = Field(4.0, gt=0.0, le=50.0, description="ALTITUDE (barometer) rate asked for, Hz")
    baro_rest_s: float = Field(
        1.5,
        ge=0.0,
        le=30.0,
        description="barometer averaged this long at rest after a landing, s (0: estimate only)",
    )
    statustext_window_s: float = Field(
        5.0, ge=0.0, le=120.0, description="STATUSTEXT this long before a refusal goes into its error, s"
    )


class ExternalConfig(FrozenConfig):
    instance: int = Field(0, ge=0, le=9, description="vehicle instance N (keys vtol/{N+1}, default ports +N)")
    mavlink_url: str | None = Field(
        None, description="GCS link, pymavlink URL (default udpin:0.0.0.0:14550+N)"
    )
    companion_mavlink_url: str | None = Field(
        None, description="the companion's MAVSDK URL (default udpin://0.0.0.0:14540+N)"
    )
    pose_port: int | None = Field(
        None, ge=1, le=65535, description="camera server pose port (default 14560+N)"
    )
    zenoh_port: int | None = Field(
        None, ge=1, le=65535, description="camera server Zenoh port (default 7447+N)"
    )
    start_ned_m: tuple[float, float, float] = Field(
        (10.0, 0.0, -30.0), description="start relative to the pad, m"
    )
    yaw_deg: float = Field(0.0, ge=-360.0, le=360.0, description="heading at the start, deg")
    trials: int = Field(1, ge=1, le=1000, description="landings in a row (a campaign against the vehicle)")
    starts: StartConfig | None = Field(None, description="draw each trial's start from this box (seeded)")
    max_consecutive_failures: int = Field(
        3, ge=1, le=1000, description="stop the run cleanly after this many failed trials in a row"
    )
    pad_offset_ned_m: tuple[float, float, float] = Field((0.0, 0.0, 0.0), description="pad in local NED, m")
    condition: str = Field("day", description="camera condition preset")
    seed: int = Field(0, ge=0, description="camera noise seed, and the seed of drawn starts")
    model: str = Field(DEFAULT_MODEL, description="detector checkpoint for the companion")
    companion_config: str | None = Field(None, description="companion YAML (default configs/companion.yaml)")
    land_timeout_s: float = Field(
        150.0, gt=0.0, le=3600.0, description="landing time limit (autopilot clock), s"
    )
    ready_timeout_s: float = Field(180.0, gt=0.0, le=3600.0, description="child start-up limit, wall s")
    command_timeout_s: float = Field(5.0, gt=0.0, le=60.0, description="companion command reply limit, s")
    readiness: ReadinessConfig = ReadinessConfig()
    positioning: PositioningConfig = PositioningConfig()
    scoring: ScoringConfig = ScoringConfig()


def scaled_start_box(box: StartConfig, scale: float) -> StartConfig:
    """A campaign start box with its horizontal half range and its heights scaled (a small vehicle flies
    a smaller box: 0.25 turns +-40 m, 20-120 m into +-10 m, 5-30 m); heights stay >= 1 m."""
    if not 0.0 < scale <= 10.0:
        raise ConfigError(f"--start-box {scale}: need 0 < SCALE <= 10")
    return box.model_copy(update={
        "half_range_xy_m": box.half_range_xy_m * scale,
        "height_min_m": max(1.0, box.height_min_m * scale), "height_max_m": max(1.0, box.height_max_m * scale),
    })  # fmt: skip


def load_external_config(path: str | Path | None = None, overrides: dict | None = None) -> ExternalConfig:
    p = path if path is not None else (DEFAULT_EXTERNAL_CONFIG if DEFAULT_EXTERNAL_CONFIG.is_file() else None)
    return load_config(ExternalConfig, p, overrides)
