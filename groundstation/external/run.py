"""Landings against an external autopilot: camera server + companion as children, this station on
the GCS link (wait until ready, take off, position, hand over), the landing commanded over
``companion/command`` and scored from the camera server's ``sim/truth`` (the autopilot's own telemetry)
against the ground the vehicle stood on before take-off (``groundstation/external/scoring.py``).

A run of ``trials`` landings writes the campaign report schema (``groundstation/campaign/report.py``)
atomically after every trial, with its plots; a refused or timed-out command fails that trial with the
autopilot's reason (its STATUSTEXT) and the run goes on, or stops cleanly after
``max_consecutive_failures`` in a row or when a child dies; an interrupt (Ctrl-C, SIGTERM) leaves the
report of every trial flown (``complete: false``).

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from groundstation.campaign.monitor import Outcome, TrialMonitor
from groundstation.campaign.starts import trial_starts
from groundstation.campaign.vehicle_link import LinkError, VehicleLink
from groundstation.external.config import POSE_BASE_PORT, ExternalConfig
from groundstation.external.fly import fly_to, take_off
from groundstation.external.gcs import LANDED_ON_GROUND, PX4_HOLD, CommandRefused, GcsError, GcsLink
from groundstation.external.ready import GroundReference, NotReady, baro_at_rest
from groundstation.external.report import ExternalReport
from groundstation.external.scoring import in_ground_frame, judge
from groundstation.procs import Child, ChildError
from msgs import CompanionPhase, Keys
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


def _wait_phase(vlink: VehicleLink, phases: tuple[CompanionPhase, ...], child: Child, timeout_s: float,
                stop: threading.Event, negate: bool = False) -> None:  # fmt: skip
    """Until the companion's phase is one of ``phases`` (or, ``negate``, none of them)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not stop.is_set():
        st = vlink.status
        if st is not None and (st.phase in phases) != negate:
            return
        if not child.alive():
            raise ChildError(child.exit_reason())
        time.sleep(0.1)
    st = vlink.status
    want = ("not " if negate else "") + "/".join(p.value for p in phases)
    raise ChildError(f"companion not {want} after {timeout_s:.0f} s (now {st.phase if st else None})")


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


def _companion_linked(vlink: VehicleLink) -> list[str]:
    """The companion's own word that its MAVLink link to the autopilot is up (it left WAIT_LINK)."""
    st = vlink.status
    if st is None:
        return ["no companion status yet"]
    return ["companion not linked to the autopilot"] if st.phase is CompanionPhase.WAIT_LINK else []


def _starts(cfg: ExternalConfig) -> list[tuple[tuple[float, float, float], float]]:
    """(start relative to the pad, yaw_deg) per trial: the fixed start, or drawn from ``cfg.starts``."""
    if cfg.starts is None:
        return [(cfg.start_ned_m, cfg.yaw_deg)] * cfg.trials
    return [(t.start_ned_m, t.yaw_deg) for t in trial_starts(cfg.seed, cfg.trials, cfg.starts)]


@dataclass
class _Flight:
    """What one run shares between trials."""

    cfg: ExternalConfig
    link: GcsLink
    vlink: VehicleLink
    children: list[Child]
    stop: threading.Event
    ground: GroundReference | None = None  # the latest ground reference (a trial begun in the air keeps it)

    @property
    def surface_z_m(self) -> float:
        """Local z of the take-off ground's surface (the pad's level when it took off from the pad)."""
        rest = self.cfg.scoring.rest_height_m
        return (self.ground.z_m if self.ground is not None else -rest) + rest


def _monitor(f: _Flight) -> tuple[str, TrialMonitor]:
    """Follow the telemetry (in the ground frame) until landed and disarmed, a timeout (autopilot clock),
    a crash or a child exit."""
    mon = TrialMonitor(f.cfg.scoring, f.cfg.land_timeout_s)
    while not f.stop.is_set():
        try:
            tr = f.vlink.truth.get(timeout=0.5)
        except queue.Empty:
            dead = [c for c in f.children if not c.alive()]
            if dead:
                mon.reason = dead[0].exit_reason()
                return Outcome.CHILD_EXITED.value, mon
            continue
        outcome = mon.update(in_ground_frame(tr, f.surface_z_m, f.cfg.pad_offset_ned_m))
        if outcome is not None:
            return outcome.value, mon
    return "interrupted", mon


def _fly_and_land(f: _Flight, start, yaw_deg: float, first: bool) -> tuple[str, TrialMonitor, float]:
    cfg = f.cfg
    if first:  # the companion boots (torch, model) while the station waits; PX4 must see it before arming
        _wait_phase(
            f.vlink, (CompanionPhase.WAIT_LINK,), f.children[1], cfg.ready_timeout_s, f.stop, negate=True
        )
    extra = (lambda: _companion_linked(f.vlink)) if cfg.readiness.require_companion else (lambda: [])
    ground = take_off(f.link, cfg.positioning, cfg.readiness, f.stop, extra)
    f.ground = ground or f.ground
    pad = cfg.pad_offset_ned_m
    target = (pad[0] + start[0], pad[1] + start[1], f.surface_z_m + pad[2] + start[2])
    positioning_s = fly_to(f.link, target, np.deg2rad(yaw_deg), cfg.positioning, cfg.readiness, f.stop)
    ready = (CompanionPhase.HOLD, CompanionPhase.DONE, CompanionPhase.ABORTED, CompanionPhase.FAILSAFE_HOLD)
    _wait_phase(f.vlink, ready, f.children[1], cfg.ready_timeout_s, f.stop)
    f.vlink.drain_truth()
    _command_land(f.vlink, cfg.ready_timeout_s)
    outcome, mon = _monitor(f)
    return outcome, mon, positioning_s


def _landing(f: _Flight, index: int, start, yaw_deg: float, rep: ExternalReport) -> None:
    """One trial, recorded whatever happens: (wait until ready, take off,) fly to the start, hand over,
    land, score. A refusal or a silent autopilot fails the trial with its reason."""
    t0 = time.monotonic()
    mon, positioning_s, outcome, reason = None, None, "landed", None
    try:
        outcome, mon, positioning_s = _fly_and_land(f, start, yaw_deg, index == 0)
        reason = mon.reason
    except CommandRefused as exc:
        outcome, reason = "refused", str(exc)
    except NotReady as exc:
        outcome, reason = "not_ready", str(exc)
    except GcsError as exc:
        outcome, reason = "command_timeout", str(exc)
    except ChildError as exc:
        outcome, reason = Outcome.CHILD_EXITED.value, str(exc)
    if outcome != "landed":
        _hold_if_flying(f.link)
    baro_h = None
    if outcome == "landed" and f.ground is not None and f.ground.baro_alt_m is not None:
        end = baro_at_rest(f.link, f.cfg.readiness.baro_rest_s, f.stop)
        baro_h = None if end is None else end - f.ground.baro_alt_m
    else:
        time.sleep(0.3)  # the companion's next status (10 Hz) reports the end of its mission
    last = mon.last if mon is not None else None
    err, ok, by_estimate = judge(last, outcome == "landed", f.cfg.scoring, baro_h, f.cfg.pad_offset_ned_m[2])
    rep.add(index, start, yaw_deg, outcome, ok, reason, mon, err, f, positioning_s, time.monotonic() - t0)
    rep.extras[-1].update({
        "final_error_z_source": "barometer" if baro_h is not None else "estimate",
        "final_error_z_estimate_m": None if by_estimate is None else by_estimate.z_m,
        "ground_baro_alt_m": None if f.ground is None else f.ground.baro_alt_m,
    })  # fmt: skip
    log.info("trial %d: %s%s", index, outcome, f" ({reason})" if reason else "")


def _hold_if_flying(link: GcsLink) -> None:
    """Best effort after a failed trial in the air: Hold, so the next trial starts from a hover."""
    s = link.state()
    if s is not None and s.armed and s.landed_state != LANDED_ON_GROUND:
        try:
            link.set_mode(PX4_HOLD)
        except GcsError as exc:
            log.warning("could not switch to Hold after a failed trial: %s", exc)


def run_external(cfg: ExternalConfig, out: Path, stop: threading.Event, report_path: Path) -> dict[str, Any]:
    """Position, land, score (``cfg.trials`` times); the report at ``report_path`` is rewritten after every
    trial and once more on the way out (whatever the way out), the children stopped and the link closed."""
    out.mkdir(parents=True, exist_ok=True)
    ep = Endpoints(cfg)
    link = GcsLink(ep.gcs_url, ("127.0.0.1", ep.pose_port))
    link.statustext_window_s = cfg.readiness.statustext_window_s
    rep = ExternalReport(cfg, out, report_path, link)
    children: list[Child] = []
    vlink = None
    try:
        rep.write()
        children.append(_camera_child(cfg, ep, out))
        children.append(_companion_child(cfg, ep, out))  # boots (torch, model) while the station waits
        children[0].wait_ready("CAMERA READY", cfg.ready_timeout_s)
        vlink = VehicleLink(Keys.for_instance(cfg.instance), ep.zenoh_endpoint, cfg.command_timeout_s)
        flight = _Flight(cfg, link, vlink, children, stop)
        failures = 0
        for i, (start, yaw) in enumerate(_starts(cfg)):
            _landing(flight, i, start, yaw, rep)
            rep.write()
            failures = 0 if rep.last_success else failures + 1
            if rep.last_outcome in (Outcome.CHILD_EXITED.value, "interrupted") or stop.is_set():
                rep.stop_reason = f"trial {i}: {rep.last_outcome}"
                break
            if failures >= cfg.max_consecutive_failures:
                rep.stop_reason = f"{failures} failed trials in a row"
                break
    except KeyboardInterrupt:
        rep.stop_reason = "interrupted"
        raise
    except (ChildError, GcsError, OSError) as exc:
        rep.stop_reason = str(exc)
        raise
    finally:
        for c in reversed(children):
            c.stop()
        if vlink is not None:
            vlink.close()
        link.close()
        rep.write(plots=True)
    return rep.report


__all__ = ["Endpoints", "GcsError", "run_external"]
