"""The campaign config (``configs/campaign.yaml``): start ranges, scoring, timeouts, processes.

Every field has a default, bounds and a unit; ``load_campaign_config`` applies command-line overrides
as dotted keys and names the bad field on error. Positions are local NED relative to the pad centre.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from companion.config import DEFAULT_MODEL
from msgs import ClockMode
from msgs.config import FrozenConfig, load_config

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_CONFIG_PATH = REPO_ROOT / "configs" / "campaign.yaml"


# Periodic streams lockstep campaigns slow down (sim-time Hz): the pose, range and landed state at every
# frame go out just before it whatever these say, and nothing between frames steers (each message costs
# the SITL, MAVSDK and the ground station's recorder a parse).
LOCKSTEP_STREAM_RATES_HZ = {
    "LOCAL_POSITION_NED": 5.0, "GLOBAL_POSITION_INT": 5.0, "ATTITUDE": 5.0, "ATTITUDE_QUATERNION": 5.0,
    "DISTANCE_SENSOR": 5.0, "EXTENDED_SYS_STATE": 2.0, "SYS_STATUS": 2.0, "GPS_RAW_INT": 2.0, "ALTITUDE": 2.0,
}  # fmt: skip

MAX_INSTANCES = 10  # instance N uses ports +N and keys vtol/{N+1}; the SITL accepts 0-9


def usable_cpus() -> int:
    """CPU cores this process may run on (its affinity mask, which containers and taskset narrow)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


class StartConfig(FrozenConfig):
    """Where trials start: uniform in a box above the pad (the paper: +-40 m, 20-120 m up)."""

    half_range_xy_m: float = Field(
        40.0, ge=0.0, le=500.0, description="north/east half range about the pad, m"
    )
    height_min_m: float = Field(20.0, ge=1.0, le=1000.0, description="lowest start height above the pad, m")
    height_max_m: float = Field(120.0, ge=1.0, le=1000.0, description="highest start height above the pad, m")
    yaw_deg: float = Field(0.0, ge=-180.0, le=180.0, description="nominal start heading, deg")
    yaw_half_range_deg: float = Field(
        0.0, ge=0.0, le=180.0, description="uniform heading spread about yaw_deg, deg"
    )

    @model_validator(mode="after")
    def _heights_ordered(self) -> StartConfig:
        if self.height_max_m < self.height_min_m:
            raise ValueError(f"height_max_m={self.height_max_m} is below height_min_m={self.height_min_m}")
        return self


class ScoringConfig(FrozenConfig):
    """Success iff within these of the pad at the end (the paper: 4 m horizontally, 1 m vertically)."""

    success_radius_xy_m: float = Field(4.0, gt=0.0, le=100.0, description="horizontal success radius, m")
    success_tol_z_m: float = Field(1.0, gt=0.0, le=100.0, description="vertical success tolerance, m")
    rest_height_m: float = Field(
        0.0,
        ge=0.0,
        le=10.0,
        description="height of the truth position above the ground when resting on the gear, m; "
        "subtracted so that a vehicle standing on the pad has zero vertical error",
    )
    contact_margin_m: float = Field(
        0.05, ge=0.0, le=2.0, description="height above rest counted as touchdown, m"
    )
    crash_speed_m_s: float = Field(
        3.0, gt=0.0, le=50.0, description="touchdown speed counted as a crash, m/s"
    )
    crash_tilt_deg: float = Field(
        60.0, gt=0.0, le=180.0, description="tilt counted as a crash (loss of control), deg"
    )


class TrialConfig(FrozenConfig):
    """Per-trial limits. Sim-time limits use truth time; wall-time limits catch hung children."""

    timeout_sim_s: float = Field(150.0, gt=0.0, le=3600.0, description="trial timeout in sim time, s")
    hung_wall_s: float = Field(60.0, gt=0.0, le=3600.0, description="window of the hung check, wall s")
    min_sim_rate: float = Field(
        0.05, gt=0.0, le=1.0, description="least sim seconds per wall second over that window, else hung"
    )
    infra_retries: int = Field(
        1,
        ge=0,
        le=5,
        description="a trial that failed on infrastructure (a child exited, hung or errored) "
        "is flown again this many times on restarted processes before it is recorded as failed; lockstep "
        "trials are deterministic, so a retry scores the same landing the first try would have",
    )
    control_timeout_s: float = Field(
        10.0, gt=0.0, le=600.0, description="wait for a sim/control or command reply, s"
    )
    align_period_s: float = Field(
        2.0,
        ge=0.0,
        le=60.0,
        description="reset on a multiple of this sim time (0: off), s; "
        "a common multiple of the SITL's frame, truth and telemetry periods",
    )
    reuse_land_wait_s: float = Field(
        5.0, gt=0.0, le=600.0, description="a reused companion refusing 'land' this long is replaced, wall s"
    )
    ready_timeout_s: float = Field(
        180.0, gt=0.0, le=3600.0, description="wait for a started child to be ready, s"
    )
    companion_ready_phases: tuple[str, ...] = Field(
        ("hold", "done", "aborted", "failsafe_hold"),
        description="companion phases in which it accepts 'land'",
    )


class ProbeConfig(FrozenConfig):
    """The paper's confidence metric: detector confidence seen from the extreme start."""

    enabled: bool = Field(True, description="run the probe after the trials")
    start_ned_m: tuple[float, float, float] = Field((40.0, 40.0, -120.0), description="probe position NED, m")
    duration_sim_s: float = Field(
        3.0, gt=0.0, le=60.0, description="sim time over which confidence is read, s"
    )


class ProcessConfig(FrozenConfig):
    """How the children are started. Config paths None: each process's own default."""

    sitl_config: str | None = Field(None, description="--config for python -m sitl")
    companion_config: str | None = Field(None, description="--config for python -m companion")
    staging_ned_m: tuple[float, float, float] = Field(
        (0.0, 0.0, -30.0), description="where the SITL spawns before the first reset, NED m"
    )
    no_camera: bool = Field(
        False, description="start the SITL without its camera (no vision landing possible)"
    )
    restart_companion_each_trial: bool = Field(
        False,
        description="start a fresh companion per trial (costs its start-up, 5-10 s); otherwise one "
        "companion per pair restarts its landing on each 'land' with no tracker or controller state "
        "carried over, so a trial replays alike either way (tests/e2e/test_campaign_determinism.py)",
    )
    start_retries: int = Field(
        2, ge=0, le=10, description="retries of a child start-up that fails before its trial begins"
    )
    stop_timeout_s: float = Field(5.0, gt=0.0, le=60.0, description="SITL: SIGTERM grace before SIGKILL, s")
    companion_stop_grace_s: float = Field(
        1.0,
        gt=0.0,
        le=60.0,
        description="companion: SIGTERM grace before SIGKILL, s (it is restarted per trial)",
    )
    lockstep_sitl_overrides: dict[str, Any] = Field(
        default_factory=lambda: {
            "clock.ack_timeout_s": 10.0,
            "clock.physics_steps_per_tick": 5,
            **{f"mavlink.rates_hz.{m}": hz for m, hz in LOCKSTEP_STREAM_RATES_HZ.items()},
        },
        description="dotted fields merged into the SITL config for campaigns (a derived YAML under out/)",
    )
    lockstep_camera_overrides: dict[str, Any] = Field(
        default_factory=lambda: {"encoding": "bgr8"},
        description="dotted fields merged into the SITL's camera config for campaigns: raw frames on "
        "loopback skip the JPEG codec both ways (the JPEG contract stays for realtime and other producers)",
    )
    lockstep_companion_overrides: dict[str, Any] = Field(
        default_factory=lambda: {
            "camera.stale_after_s": 5.0,
            "link.pose_wait_s": 2.0,
            "link.telemetry_rate_hz": 5.0,
            "detector.runtime": "onnx",
        },
        description="dotted fields merged into the companion config for campaigns: in lockstep the sim "
        "waits for the companion, so the wall-clock timeouts meant for a real camera only add noise",
    )
    extra_sitl_args: tuple[str, ...] = Field((), description="extra command-line arguments for the SITL")
    extra_companion_args: tuple[str, ...] = Field(
        (), description="extra command-line arguments for the companion"
    )


class CampaignConfig(FrozenConfig):
    trials: int = Field(10, ge=1, le=10000, description="number of trials")
    condition: str = Field("day", min_length=1, description="weather/lighting condition name")
    seed: int = Field(0, ge=0, le=2**31 - 1, description="campaign seed: starts and per-trial sim seeds")
    workers: int | Literal["auto"] = Field(
        "auto",
        description="independent SITL+companion pairs, 1-10, or 'auto': one per CPU core this process "
        "may use (measured on 2 cores: 2 pairs 9.4x by day and 10.9x at night, 3 pairs 9.3x / 9.2x, 4 pairs "
        "9.5x / 7.9x; docs/performance.md), at most the trials",
    )
    clock: ClockMode = Field(ClockMode.LOCKSTEP, description="SITL clock")
    model: str = Field(DEFAULT_MODEL, min_length=1, description="detector checkpoint for the companion")
    out_dir: str = Field("out/campaign", min_length=1, description="logs, plots and report go here")
    first_instance: int = Field(0, ge=0, le=9, description="instance number of worker 0 (vtol/{N+1})")
    progress: bool = Field(True, description="show a live progress display")
    order: Literal["highest_first", "index"] = Field(
        "highest_first",
        description="the order trials are flown in: highest start first (a trial's length "
        "grows with its height, so the workers finish together) or by index; results are merged by index",
    )
    record: bool = Field(
        False, description="write each trial as a Foxglove MCAP (recording.mcap beside gcs.tlog)"
    )
    start: StartConfig = StartConfig()
    scoring: ScoringConfig = ScoringConfig()
    trial: TrialConfig = TrialConfig()
    probe: ProbeConfig = ProbeConfig()
    processes: ProcessConfig = ProcessConfig()

    @field_validator("workers")
    @classmethod
    def _workers_range(cls, v: int | str) -> int | str:
        if isinstance(v, int) and not 1 <= v <= MAX_INSTANCES:
            raise ValueError(f"workers={v}: need 1-{MAX_INSTANCES} or 'auto'")
        return v

    @model_validator(mode="after")
    def _instances_fit(self) -> CampaignConfig:
        if self.first_instance + self.worker_count() > MAX_INSTANCES:
            raise ValueError(
                f"first_instance={self.first_instance} + workers={self.worker_count()} exceeds {MAX_INSTANCES} instances"
            )
        return self

    def worker_count(self) -> int:
        """The pairs this campaign runs: ``workers``, or for 'auto' one per usable core (at most the
        trials and the instances left after ``first_instance``)."""
        if self.workers != "auto":
            return min(int(self.workers), self.trials)
        return max(1, min(usable_cpus(), self.trials, MAX_INSTANCES - self.first_instance))


def load_campaign_config(
    path: str | Path | None = None, overrides: dict[str, Any] | None = None
) -> CampaignConfig:
    """Load the campaign YAML (default ``configs/campaign.yaml`` when it exists) with dotted overrides."""
    if path is None and DEFAULT_CONFIG_PATH.is_file():
        path = DEFAULT_CONFIG_PATH
    return load_config(CampaignConfig, path, overrides)
