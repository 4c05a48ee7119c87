"""The companion's one validated, frozen config (``configs/companion.yaml``), section by section.

Every field has a default, bounds and a unit in its description. The command line overrides fields
through ``load_companion_config(path, overrides)`` with dotted keys (``link.mavlink_url``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from msgs.config import FrozenConfig, load_config

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent.parent / "configs" / "companion.yaml"
# The detector the companion, campaigns, launch and the demo fly unless told otherwise: the experiment's
# validated fine-tune (docs/experiment.md, "Shipping the better model"). The base model it was retrained
# from, models/helipad.pt, stays the experiment's baseline and the start of every fine-tune.
DEFAULT_MODEL = "models/helipad_robust.pt"


class LinkConfig(FrozenConfig):
    """MAVLink (MAVSDK) and Zenoh endpoints. Empty strings mean: derive from the instance number."""

    instance: int = Field(0, ge=0, le=9, description="vehicle instance N (sysid N+1, ports 14540+N, 7447+N)")
    mavlink_url: str = Field("", description="MAVSDK connection URL; '' -> udpin://0.0.0.0:{14540+N}")
    zenoh_connect: str = Field("", description="Zenoh endpoint to connect to; '' -> tcp/127.0.0.1:{7447+N}")
    key_prefix: str = Field("", description="Zenoh key prefix; '' -> vtol/{N+1}")
    mavsdk_system_id: int = Field(0, ge=0, le=255, description="MAVSDK's own sysid; 0 -> the vehicle's sysid")
    mavsdk_component_id: int = Field(195, ge=1, le=255, description="MAVSDK's own component id (onboard)")
    connect_timeout_s: float = Field(
        30.0, gt=0, le=600, description="log a warning each time this passes without an autopilot [s]"
    )
    telemetry_rate_hz: float = Field(50.0, gt=0, le=200, description="requested attitude/position rate [Hz]")
    camera_above_range_zero_m: float = Field(
        1.2, ge=0, le=20, description="camera height above the rangefinder's zero (SITL: gear bottom) [m]"
    )
    pose_wait_s: float = Field(0.25, ge=0, le=2, description="max wait for telemetry at a frame's stamp [s]")


class CameraConfig(FrozenConfig):
    """Camera source. ``source``: 'zenoh' or 'opencv:DEVICE_FILE_OR_URL'. Intrinsics are for OpenCV only."""

    source: str = Field("zenoh", description="'zenoh' or 'opencv:<device index | file | URL>'")
    nominal_period_s: float = Field(
        0.1, gt=0, le=5, description="frame period assumed for the first frame [s]"
    )
    stale_after_s: float = Field(0.5, gt=0, le=10, description="no frame for this long -> camera stale [s]")
    max_payload_bytes: int = Field(
        8 * 1024 * 1024, ge=1024, description="larger payloads are dropped [bytes]"
    )
    fov_deg: float = Field(
        90.0, gt=1, lt=179, description="OpenCV: horizontal field of view if fx unset [deg]"
    )
    fx_px: float = Field(0.0, ge=0, description="OpenCV: focal length x; 0 -> from fov_deg [px]")
    fy_px: float = Field(0.0, ge=0, description="OpenCV: focal length y; 0 -> equal to fx [px]")
    cx_px: float = Field(-1.0, description="OpenCV: principal point x; < 0 -> image centre [px]")
    cy_px: float = Field(-1.0, description="OpenCV: principal point y; < 0 -> image centre [px]")


class DetectorConfig(FrozenConfig):
    model_path: str = Field(DEFAULT_MODEL, description="checkpoint (.pt) or ensemble directory")
    min_confidence: float = Field(0.25, ge=0, le=1, description="detections below this are ignored")
    num_threads: int = Field(
        1, ge=1, le=64, description="torch threads for inference; 1 on a shared 2-core computer (2 spin)"
    )
    pad_side_m: float = Field(
        20.0,
        ge=0,
        le=500,
        description="side of the touchdown square the companion lands on (the "
        "landing site's survey); with size_gate_ratio, detections of another size are ignored; 0 = no gate [m]",
    )
    size_gate_ratio: float = Field(
        2.0,
        ge=0,
        le=100,
        description="a detection counts only if its longer side, on the ground at the "
        "vehicle's height, is within this factor of pad_side_m (cars, roof details and whole-frame boxes "
        "are not a 20 m pad); 0 = off",
    )
    pad_hint_ne_m: tuple[float, float] | None = Field(
        None,
        description="the landing site's surveyed position (north, east) in the autopilot's local NED frame, "
        "if the companion is told it: detections whose box centre, cast onto the ground, lies farther than "
        "pad_hint_radius_m from it are ignored (another helipad nearby is not the target; "
        "companion/perception/pad_hint.py); null = not told [m]",
    )
    pad_hint_radius_m: float = Field(
        15.0,
        gt=0,
        le=2000,
        description="how far from pad_hint_ne_m a detection seen from the ground may lie: half the pad's side "
        "(a box around the part of the pad in view is centred off its centre) plus the survey's error and the "
        "local frame's drift [m]",
    )
    pad_hint_radius_per_m: float = Field(
        0.2,
        ge=0,
        le=10,
        description="... plus this much per metre of height: the ground cast's angular error (attitude, the "
        "camera's mounting, the height, a loose box), 0.2 ~ 11 deg: 39 m at the top of the approach, 120 m; "
        "0 = one radius at every height [m/m]",
    )
    merge_iou: float = Field(
        0.3,
        ge=0,
        le=1,
        description="after the gates, a box overlapping a better one by more than this IoU is the same pad: "
        "they merge into one box on the best one's centre with their score-weighted mean size (a tight and a "
        "loose box of one pad); 1 = off",
    )
    merge_nested_ios: float = Field(
        0.8,
        ge=0,
        le=1,
        description="... and so is one with this share of the smaller box inside the other (the pad's "
        "marking inside the pad, the pad inside its pavement: nested boxes of a pad's size are one pad); "
        "0 = off",
    )
    search_tiles: int = Field(
        2,
        ge=0,
        le=4,
        description="while nothing is tracked (or the target is smaller than search_below_px), "
        "detect on the whole frame plus search_tiles x search_tiles overlapping crops in one batch "
        "(companion/perception/tiled.py; 2: a pad 120 m below at ~28 px instead of 16 px); 0 = off",
    )
    search_min_confidence: float = Field(
        0.5, ge=0, le=1, description="the search step's own score floor (more crops see more clutter)"
    )
    search_below_px: float = Field(
        48.0,
        ge=0,
        le=10000,
        description="a target narrower than this (in frame pixels; 48 px is a 20 m "
        "pad ~95 m below through 90 deg on 448 px) is still searched for with the crops [px]",
    )
    search_focus: bool = Field(
        False,
        description="while a target is tracked (too small, or missed on the last frame), the search step "
        "looks at the whole frame plus one crop of the tiles' size centred on it: 2 network inputs instead "
        "of 1 + search_tiles^2; with nothing tracked it searches all the tiles",
    )
    integrate_frames: int = Field(
        0,
        ge=0,
        le=15,
        description="dark frames from a nearly still camera: detect on the per-pixel median of the last N "
        "frames, contrast-stretched (companion/perception/integrate.py; rain streaks and noise change per "
        "frame, the pad does not); odd N, 0 = off",
    )
    integrate_dark_below: float = Field(
        0.25, gt=0, lt=1, description="integrate only frames darker than this mean max(B, G, R) in [0, 1]"
    )
    integrate_max_shift_px: float = Field(
        40.0,
        ge=0,
        le=500,
        description="the frames are aligned on the ground plane from the vehicle's poses at them; integrate "
        "only while the view moved less than this over the window (larger motions smear what the poses "
        "get wrong) [px]",
    )
    integrate_white: float = Field(
        0.6, gt=0, le=1, description="the integrated frame's 99th brightness percentile is stretched to this"
    )
    runtime: Literal["torch", "onnx"] = Field(
        "torch",
        description="inference runtime for a .pt checkpoint: torch, or onnx (the same weights "
        "exported once to ONNX, cached by their sha256, and run by onnxruntime: raw outputs within 1e-5 of "
        "torch's, about a third less CPU per frame)",
    )

    @model_validator(mode="after")
    def _search_tiles_valid(self) -> DetectorConfig:
        if self.search_tiles == 1:
            raise ValueError("search_tiles must be 0 (off) or >= 2 (1 is the plain detector)")
        if self.integrate_frames > 1 and self.integrate_frames % 2 == 0:
            raise ValueError(f"integrate_frames must be 0 (off) or odd, got {self.integrate_frames}")
        return self


class TrackerConfig(FrozenConfig):
    """SORT parameters (paper: max_age 10, min_hits 3, IoU 0.3)."""

    max_age: int = Field(10, ge=1, le=1000, description="frames a track survives without a match")
    min_hits: int = Field(3, ge=1, le=100, description="matches before a track is confirmed")
    iou_threshold: float = Field(0.3, gt=0, lt=1, description="minimum IoU for an assignment")


class PidAxisConfig(FrozenConfig):
    kp: float = Field(0.3, ge=0, description="proportional gain [1/s]")
    ki: float = Field(0.0, ge=0, description="integral gain [1/s^2]")
    kd: float = Field(0.0, ge=0, description="derivative gain [-]")
    integral_limit_m_s: float = Field(0.5, ge=0, description="anti-windup clamp on the I term [m/s]")
    derivative_tau_s: float = Field(0.3, gt=0, description="first-order filter on the derivative [s]")


class ControlConfig(FrozenConfig):
    """Landing controller: box error -> NED velocity. Heights are above the pad (ground)."""

    horizontal: PidAxisConfig = PidAxisConfig(kp=0.4, ki=0.02, kd=0.1)
    vertical: PidAxisConfig = PidAxisConfig(kp=0.3, ki=0.0, kd=0.0)
    max_horizontal_speed_m_s: float = Field(1.0, gt=0, le=20, description="clip on |v_xy| command [m/s]")
    max_descent_speed_m_s: float = Field(1.0, gt=0, le=10, description="clip on the down command [m/s]")
    max_climb_speed_m_s: float = Field(1.0, gt=0, le=10, description="clip on the up command [m/s]")
    max_accel_m_s2: float = Field(1.0, gt=0, le=20, description="rate limit on the command [m/s^2]")
    align_cone_deg: float = Field(10.0, gt=0, lt=80, description="descend only within this cone [deg]")
    target_box_frac: float = Field(0.5, gt=0, le=1, description="target box width / image width at hand-over")
    handover_size_ratio: float = Field(0.9, gt=0, le=1, description="box size / target size that hands over")
    final_descent_speed_m_s: float = Field(1.0, gt=0, le=5, description="final descent rate [m/s]")
    touchdown_speed_m_s: float = Field(0.5, gt=0, le=5, description="final descent rate at touchdown [m/s]")
    flare_range_m: float = Field(4.0, ge=0, le=50, description="slow down linearly below this range [m]")
    pad_estimate_alpha: float = Field(0.3, gt=0, le=1, description="weight of a new pad position fix [-]")
    border_margin_px: float = Field(
        3.0, ge=0, description="a box this near the edge overflows the frame [px]"
    )


class MissionConfig(FrozenConfig):
    """The landing mission's decisions (companion/mission.py). Heights are above the ground (pad)."""

    auto_land: bool = Field(False, description="start landing as soon as the vehicle holds in the air")
    takeoff_if_on_ground: bool = Field(True, description="arm and take off when started on the ground")
    takeoff_height_m: float = Field(
        30.0, gt=1, le=500, description="take-off height if started on ground [m]"
    )
    takeoff_done_frac: float = Field(
        0.9, gt=0, le=1, description="the take-off is done at this share of takeoff_height_m [-]"
    )
    offboard_retry_s: float = Field(
        2.0, ge=0, le=60, description="after a refused offboard start, hold this long before retrying [s]"
    )
    acquire_hold_s: float = Field(
        2.0, ge=0, le=60, description="with nothing seen, hold this long before moving to search_height_m [s]"
    )
    search_height_m: float = Field(
        60.0,
        gt=1,
        le=1000,
        description="height the search climbs or descends to and holds: the lens's "
        "view there covers the start box (+-40 m at 90 deg) and the detector still sees the pad at night [m]",
    )
    search_speed_m_s: float = Field(
        1.5, gt=0, le=10, description="vertical speed while moving to search_height_m, up or down [m/s]"
    )
    search_height_tol_m: float = Field(
        1.0, ge=0, le=50, description="within this of search_height_m the search holds its height [m]"
    )
    lost_after_s: float = Field(1.0, gt=0, le=30, description="no confirmed target for this long -> lost [s]")
    coast_between_fixes: bool = Field(
        True,
        description="target unseen but not yet lost (lost_after_s): keep the last fix's velocity "
        "command instead of stopping (a detector that sees the pad in some frames only); false: stop and hold",
    )
    blind_final_max_height_m: float = Field(
        30.0, ge=0, le=200, description="target lost while aligned below this height -> final descent [m]"
    )
    final_handover_height_m: float = Field(
        30.0,
        ge=0,
        le=200,
        description="aligned at or below this height -> final descent on the pad "
        "estimate, the detector no longer steering (0: only when the box overflows the frame) [m]",
    )
    touchdown_range_m: float = Field(0.6, ge=0, le=20, description="rangefinder reading at touchdown [m]")
    landed_disarm_wait_s: float = Field(
        5.0, gt=0, le=60, description="disarm if still armed after landing [s]"
    )
    min_step_s: float = Field(
        1e-3, gt=0, le=0.1, description="a shorter time between steps is taken as this (controller dt) [s]"
    )
    max_step_s: float = Field(
        1.0,
        gt=0,
        le=10,
        description="a longer time between steps is taken as this, so a late frame does "
        "not jump the controller's rate limits and integrators [s]",
    )

    @model_validator(mode="after")
    def _check_step_range(self) -> MissionConfig:
        if self.min_step_s >= self.max_step_s:
            raise ValueError(f"min_step_s ({self.min_step_s}) must be below max_step_s ({self.max_step_s})")
        return self


class StatusConfig(FrozenConfig):
    rate_hz: float = Field(10.0, gt=0, le=100, description="companion/status publish rate [Hz]")


class CompanionConfig(FrozenConfig):
    link: LinkConfig = LinkConfig()
    camera: CameraConfig = CameraConfig()
    detector: DetectorConfig = DetectorConfig()
    tracker: TrackerConfig = TrackerConfig()
    control: ControlConfig = ControlConfig()
    mission: MissionConfig = MissionConfig()
    status: StatusConfig = StatusConfig()

    @model_validator(mode="after")
    def _check_camera_source(self) -> CompanionConfig:
        src = self.camera.source
        if src != "zenoh" and not (src.startswith("opencv:") and len(src) > len("opencv:")):
            raise ValueError(f"camera.source must be 'zenoh' or 'opencv:<src>', got {src!r}")
        return self


def load_companion_config(
    path: str | Path | None = DEFAULT_CONFIG_PATH, overrides: dict[str, Any] | None = None
) -> CompanionConfig:
    """Load and validate; ``overrides`` are dotted keys, None values are ignored."""
    return load_config(CompanionConfig, path, overrides)
