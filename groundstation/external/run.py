"""One landing against an external autopilot: camera server + companion as children, this station on
the GCS link (take off, position, hand over), the landing commanded over ``companion/command`` and
scored from the camera server's ``sim/truth`` (the autopilot's own telemetry).

Simplified: the autopilot's position estimate stands in for the truth (on a bench that is all there
is; against our SITL the test checks the SITL's real truth as well). The companion gets a derived config
with ``mission.takeoff_if_on_ground: false``: this station flies the take-off and the positioning, so
the companion must not take off by itself (its own config is read, that one field changed, and the
result written next to the logs).
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from groundstation.campaign.link import LinkError, VehicleLink
from groundstation.campaign.scoring import final_error, is_success, tilt_deg, wilson_interval
from groundstation.campaign.starts import trial_starts
from groundstation.external.config import POSE_BASE_PORT, ExternalConfig
from groundstation.external.fly import fly_to, take_off
from groundstation.external.gcs import GcsError, GcsLink
from groundstation.procs import Child, ChildError
from msgs import CompanionPhase, Keys, SimTruth
from msgs.companion import CompanionOp
from msgs.config import read_yaml
from msgs.keys import instance_ports

log = logging.getLogger(__name__)


class Endpoints:
    """The URLs and ports of one external run, from the config and the instance defaults."""

    def __init__(self, cfg: ExternalConfig) -> None:
        p = instance_ports(cfg.instance)
        self.gcs_url = cfg.mavlink_url or f"udpin:0.0.0.0:{p.mavlink_gcs_port}"
        self.companion_url = cfg.companion_mavlink_url or f"udpin://0.0.0.0:{p.mavlink_offboard_port}"
        self.pose_port = cfg.pose_port or POSE_BASE_PORT + cfg.instance
        self.zenoh_port = cfg.zenoh_port or p.zenoh_port
        self.zenoh_endpoint = f"tcp/127.0.0.1:{self.zenoh_port}"


def _camera_child(cfg: ExternalConfig, ep: Endpoints, out: Path) -> Child:
    argv = [sys.executable, "-m", "sitl.camera", "serve", "--pose-from", f"udpin:127.0.0.1:{ep.pose_port}",
            "--instance", str(cfg.instance), "--zenoh-port", str(ep.zenoh_port), "--condition", cfg.condition,
            "--seed", str(cfg.seed), "--pad-offset-ned", *map(str, cfg.pad_offset_ned_m),
            "--stats-out", str(out / "camera_stats.json")]  # fmt: skip
    return Child("camera", argv, out / "camera.log", env={"OMP_NUM_THREADS": "1"})


COMPANION_DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "companion.yaml"


def companion_config(cfg: ExternalConfig, out: Path) -> Path:
    """The companion's YAML with take-off left to this station; written to ``out/companion.yaml``."""
    data = read_yaml(cfg.companion_config or COMPANION_DEFAULT_CONFIG)
    data.setdefault("mission", {})["takeoff_if_on_ground"] = False
    path = out / "companion.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _companion_child(cfg: ExternalConfig, ep: Endpoints, out: Path) -> Child:
    argv = [sys.executable, "-m", "companion", "--instance", str(cfg.instance), "--mavlink", ep.companion_url,
            "--zenoh-connect", ep.zenoh_endpoint, "--model", str(Path(cfg.model).resolve()),
            "--stats-json", str(out / "companion_stats.json"), "--config", str(companion_config(cfg, out))]  # fmt: skip
    return Child("companion", argv, out / "companion.log", env={"OMP_NUM_THREADS": "1"})


def _wait_phase(vlink: VehicleLink, phase: CompanionPhase, child: Child, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        st = vlink.status
        if st is not None and st.phase is phase:
            return
        if not child.alive():
            raise ChildError(child.exit_reason())
        time.sleep(0.1)
    st = vlink.status
    raise ChildError(
        f"companion not in {phase.value} after {timeout_s:.0f} s (now {st.phase if st else None})"
    )


def _command_land(vlink: VehicleLink, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    err = "no reply"
    while time.monotonic() < deadline:
        try:
            rep = vlink.companion_command(CompanionOp.LAND)
            if rep.ok:
                return
            err = rep.error or "refused"
        except LinkError as exc:
            err = str(exc)
        time.sleep(0.5)
    raise ChildError(f"companion refused 'land': {err}")


def _monitor(vlink: VehicleLink, cfg: ExternalConfig, children: list[Child], stop: threading.Event):
    """Follow the truth until landed and disarmed, a timeout (autopilot clock) or a child exit."""
    t0: float | None = None
    last: SimTruth | None = None
    while not stop.is_set():
        try:
            tr = vlink.truth.get(timeout=0.5)
        except queue.Empty:
            dead = [c for c in children if not c.alive()]
            if dead:
                return "child_exit", last, dead[0].exit_reason()
            continue
        last = tr
        t0 = tr.t_s if t0 is None else t0
        if tr.landed and not tr.armed:
            return "landed", tr, None
        if tilt_deg(tr.quat_wxyz) > cfg.scoring.crash_tilt_deg:
            return "crash", tr, f"tilt {tilt_deg(tr.quat_wxyz):.0f} deg"
        if tr.t_s - t0 > cfg.land_timeout_s:
            return "timeout", tr, f"not landed after {cfg.land_timeout_s:.0f} s"
    return "interrupted", last, None


def _starts(cfg: ExternalConfig) -> list[tuple[tuple[float, float, float], float]]:
    """(start relative to the pad, yaw_deg) per trial: the fixed start, or drawn from ``cfg.starts``."""
    if cfg.starts is None:
        return [(cfg.start_ned_m, cfg.yaw_deg)] * cfg.trials
    return [(t.start_ned_m, t.yaw_deg) for t in trial_starts(cfg.seed, cfg.trials, cfg.starts)]


def _landing(link, vlink, cfg, children, start, yaw_deg, first: bool, stop) -> dict[str, Any]:
    """One trial: (take off,) fly to the start, hand over, land, score."""
    target = tuple(float(a + b) for a, b in zip(cfg.pad_offset_ned_m, start, strict=True))
    take_off(link, cfg.positioning, stop)
    positioning_s = fly_to(link, target, np.deg2rad(yaw_deg), cfg.positioning, stop)
    if first:  # later trials find the companion DONE; a new 'land' restarts it from there
        _wait_phase(vlink, CompanionPhase.HOLD, children[1], cfg.ready_timeout_s)
    vlink.drain_truth()
    _command_land(vlink, cfg.ready_timeout_s)
    t_land_wall = time.monotonic()
    outcome, last, reason = _monitor(vlink, cfg, children, stop)
    time.sleep(0.3)  # the companion's next status (10 Hz) reports the end of its mission
    phase = vlink.status.phase.value if vlink.status else None
    err = None if last is None else final_error(last.pos_ned_m, last.pad_ned_m, cfg.scoring)
    return {
        "success": outcome == "landed" and err is not None and is_success(err, cfg.scoring),
        "outcome": outcome, "reason": reason, "companion_phase": phase,
        "final_error_xy_m": None if err is None else err.xy_m, "final_error_z_m": None if err is None else err.z_m,
        "final_pos_ned_m": None if last is None else list(last.pos_ned_m), "start_ned_m": list(start),
        "yaw_deg": yaw_deg, "positioning_wall_s": positioning_s, "landing_wall_s": time.monotonic() - t_land_wall,
    }  # fmt: skip


def run_external(cfg: ExternalConfig, out: Path, stop: threading.Event) -> dict[str, Any]:
    """Position, land, score (``cfg.trials`` times); the children are stopped and the link closed on the way
    out. The report's top-level trial fields are those of the first trial; ``trials`` lists them all."""
    out.mkdir(parents=True, exist_ok=True)
    ep = Endpoints(cfg)
    link = GcsLink(ep.gcs_url, ("127.0.0.1", ep.pose_port))
    children: list[Child] = []
    vlink = None
    trials: list[dict[str, Any]] = []
    wall0 = time.monotonic()
    try:
        children.append(_camera_child(cfg, ep, out))
        children.append(_companion_child(cfg, ep, out))  # boots (torch, model) while the vehicle climbs
        children[0].wait_ready("CAMERA READY", cfg.ready_timeout_s)
        vlink = VehicleLink(Keys.for_instance(cfg.instance), ep.zenoh_endpoint, cfg.command_timeout_s)
        for i, (start, yaw) in enumerate(_starts(cfg)):
            trials.append(_landing(link, vlink, cfg, children, start, yaw, i == 0, stop))
            log.info("trial %d: %s", i, trials[-1]["outcome"])
            if stop.is_set() or trials[-1]["outcome"] not in ("landed",):
                break  # a vehicle that did not land (or a dead child) cannot start the next trial
    finally:
        for c in reversed(children):
            c.stop()
        if vlink is not None:
            vlink.close()
        link.close()
    n_ok = sum(t["success"] for t in trials)
    return {
        **trials[0], "trials": trials, "success_rate": n_ok / len(trials), "ci95": wilson_interval(n_ok, len(trials)),
        "wall_time_s": time.monotonic() - wall0, "condition": cfg.condition, "model": cfg.model,
        "gcs_link": dict(link.counts),
    }  # fmt: skip


__all__ = ["Endpoints", "GcsError", "run_external"]
