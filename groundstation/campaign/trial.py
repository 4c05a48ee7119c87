"""One landing trial on a running pair, and the detection-confidence probe.

Sequence (chosen so that a trial in lockstep replays to the bit whatever ran before it on the pair):
pause the sim, reset it to the trial's start, condition and seed, wait until the companion accepts
``land``, command ``land``, resume, then watch truth until the monitor says the trial is over. Every
failure becomes a result with an outcome and a reason: nothing is dropped. A result whose outcome
is CHILD_EXITED, HUNG or ERROR marks the pair for a restart.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from groundstation.campaign.config import CampaignConfig
from groundstation.campaign.monitor import CSV_HEADER, Outcome, TrialMonitor
from groundstation.campaign.pair import Pair
from groundstation.campaign.report import TrialResult
from groundstation.campaign.scoring import final_error, is_success
from groundstation.campaign.starts import TrialStart
from groundstation.campaign.vehicle_link import LinkError
from groundstation.procs import ChildError
from msgs import SimOp, SimTruth
from msgs.companion import CompanionOp
from msgs.sim import SimControlRequest

log = logging.getLogger(__name__)

RESTART_OUTCOMES = frozenset({Outcome.CHILD_EXITED, Outcome.HUNG, Outcome.ERROR})
START_MATCH_M = 0.5  # the first truth sample of a trial must be this close to the requested start


class Interrupted(Exception):
    """The campaign is stopping (Ctrl-C or SIGTERM)."""


@dataclass
class TrialPaths:
    truth_csv: Path
    tlog: Path


def _control(pair: Pair, req: SimControlRequest) -> dict[str, Any]:
    assert pair.link is not None
    rep = pair.link.sim_control(req)
    if not rep.ok:
        raise LinkError(f"sim/control {req.op.value} refused: {rep.error}")
    return rep.data


def _camera(pair: Pair, enabled: bool) -> None:
    """Switch the SITL camera; a SITL without the op is logged, not fatal (it only costs determinism)."""
    try:
        _control(pair, SimControlRequest(op=SimOp.CAMERA, enabled=enabled))
    except LinkError as exc:
        log.warning("camera %s: %s", "on" if enabled else "off", exc)


def _reset(pair: Pair, start: TrialStart, condition: str) -> float | None:
    req = SimControlRequest(
        op=SimOp.RESET,
        start_ned_m=start.start_ned_m,
        yaw_deg=start.yaw_deg,
        condition=condition,
        seed=start.sim_seed,
    )
    t_s = _control(pair, req).get("t_s")
    return float(t_s) if isinstance(t_s, int | float) else None


def fresh_companion(pair: Pair, start: TrialStart, condition: str, cfg: CampaignConfig) -> None:
    """Restart the companion with the camera off, so that it has seen no frame when the trial starts.

    The sim stays paused while the companion boots (its imports then have the CPU to themselves),
    and runs with the vehicle reset hovering (armed, Hold) from its first status on, so that MAVSDK
    sees live telemetry and the companion settles in Hold instead of taking off.
    """
    # Pause first, while the old companion still acknowledges frames: a lockstep SITL holding a frame
    # for a companion that is gone would only hear the pause after its ack timeout.
    _control(pair, SimControlRequest(op=SimOp.PAUSE))
    _camera(pair, False)
    pair.stop_companion()
    _reset(pair, start, condition)
    pair.launch_companion()
    assert pair.companion is not None
    pair.companion.wait_ready(pair.companion_up, cfg.trial.ready_timeout_s)
    _control(pair, SimControlRequest(op=SimOp.RESUME))
    pair.wait_companion_ready(cfg.trial.ready_timeout_s)


def _align(pair: Pair, period_s: float) -> None:
    """Step the paused sim to the next multiple of ``period_s`` of sim time.

    The SITL schedules frames, truth and telemetry on its absolute step count; resetting on a
    common multiple of their periods gives every trial the same schedule relative to its start.
    """
    t_s = float(_control(pair, SimControlRequest(op=SimOp.PAUSE)).get("t_s", 0.0))
    gap_s = math.ceil(t_s / period_s - 1e-9) * period_s - t_s
    if gap_s > 1e-9:
        _control(pair, SimControlRequest(op=SimOp.STEP, duration_s=gap_s))


def _paused_reset(pair: Pair, start: TrialStart, condition: str, cfg: CampaignConfig) -> float | None:
    """Pause, camera off, align, reset to the trial's start; the reset's sim time."""
    assert pair.link is not None
    _control(pair, SimControlRequest(op=SimOp.PAUSE))
    _camera(pair, False)
    if cfg.trial.align_period_s > 0:
        _align(pair, cfg.trial.align_period_s)
    reset_t = _reset(pair, start, condition)
    pair.link.drain_truth()
    return reset_t


def _command_land(pair: Pair, cfg: CampaignConfig) -> bool:
    """Command 'land' until the mission takes it (it replies once it has); False if it keeps refusing.

    A fresh companion is first waited for in a phase that accepts 'land'; a reused one takes it in any
    phase but the touchdown (the landing in progress restarts from Hold), which it is given
    ``reuse_land_wait_s`` to leave."""
    assert pair.link is not None
    if cfg.processes.restart_companion_each_trial:
        pair.wait_companion_ready(cfg.trial.ready_timeout_s)
    deadline = time.monotonic() + cfg.trial.reuse_land_wait_s
    while True:
        rep = pair.link.companion_command(CompanionOp.LAND)
        if rep.ok:
            return True
        dead = pair.dead_child()
        if dead:
            raise ChildError(dead)
        if time.monotonic() > deadline:
            log.warning("companion refused 'land': %s", rep.error)
            return False
        time.sleep(0.05)


def prepare(pair: Pair, start: TrialStart, condition: str, cfg: CampaignConfig) -> float | None:
    """Pause with the camera off, align, reset to the start, command land, camera on, resume.

    With one companion for all trials, it restarts its landing on the 'land'; one that will not is
    replaced by a fresh one.

    The companion's frame loop acts on 'land' at its next frame; with the camera off until the
    command has been taken, that is the first frame of the trial in every run, whatever the timing.
    Returns the sim time of the reset (None if the SITL did not say).
    """
    assert pair.link is not None
    if cfg.processes.restart_companion_each_trial:
        for attempt in range(cfg.processes.start_retries + 1):
            try:
                fresh_companion(pair, start, condition, cfg)
                break
            except ChildError as exc:  # before the trial began: not the landing's failure
                if attempt == cfg.processes.start_retries:
                    raise
                pair.start_failures += 1
                log.warning("trial %d: companion start failed (%s); retrying", start.index, exc)
    reset_t = _paused_reset(pair, start, condition, cfg)
    if not _command_land(pair, cfg):
        if cfg.processes.restart_companion_each_trial:
            raise LinkError("the companion refused 'land'")
        log.warning(
            "trial %d: the companion would not restart its landing; starting a fresh one", start.index
        )
        fresh_companion(pair, start, condition, cfg)
        reset_t = _paused_reset(pair, start, condition, cfg)
        if not _command_land(pair, cfg):
            raise LinkError("a fresh companion refused 'land'")
    _camera(pair, True)
    _control(pair, SimControlRequest(op=SimOp.RESUME))
    return reset_t


def _near_start(s: SimTruth, start: TrialStart) -> bool:
    d = [s.pos_ned_m[i] - s.pad_ned_m[i] - start.start_ned_m[i] for i in range(3)]
    return math.sqrt(sum(x * x for x in d)) <= START_MATCH_M


def watch(
    pair: Pair,
    start: TrialStart,
    reset_t: float | None,
    mon: TrialMonitor,
    cfg: CampaignConfig,
    stop: threading.Event,
) -> Outcome:
    """Feed truth to the monitor until the trial ends; a dead, silent or crawling child ends it too.

    The trial's samples are those after the reset's sim time (the reset's own sample may or may not
    have been drained, so it never counts); without a reset time, those from the first one near the
    start. Hung: over each ``hung_wall_s`` of wall time, sim time must advance by ``min_sim_rate``
    times that (a lockstep SITL whose companion stops acknowledging crawls at one frame per ack
    timeout).
    """
    assert pair.link is not None
    tc = cfg.trial
    started = False
    check_wall, check_sim = time.monotonic(), 0.0
    while True:
        if stop.is_set():
            raise Interrupted
        dead = pair.dead_child()
        if dead:
            mon.reason = dead
            return Outcome.CHILD_EXITED
        try:
            s = pair.link.truth.get(timeout=0.1)
        except queue.Empty:
            s = None
        if s is not None and not started:
            started = s.t_s > reset_t if reset_t is not None else _near_start(s, start)
            check_sim = s.t_s
        if s is not None and started:
            outcome = mon.update(s)
            if outcome is not None:
                return outcome
        now = time.monotonic()
        if now - check_wall >= tc.hung_wall_s:
            if not started or mon.last is None:
                mon.reason = f"no truth sample at the start within {tc.hung_wall_s:.0f} s of wall time"
                return Outcome.HUNG
            if mon.last.t_s - check_sim < tc.min_sim_rate * tc.hung_wall_s:
                mon.reason = f"sim time (nearly) stopped: {mon.last.t_s - check_sim:.2f} s sim in {tc.hung_wall_s:.0f} s wall"
                return Outcome.HUNG
            check_wall, check_sim = now, mon.last.t_s


def run_trial(
    pair: Pair, start: TrialStart, cfg: CampaignConfig, paths: TrialPaths, stop: threading.Event, rel_to: Path
) -> TrialResult:
    """Run one trial on ``pair`` and score it; never raises except Interrupted."""
    wall0 = time.monotonic()
    mon = TrialMonitor(cfg.scoring, cfg.trial.timeout_sim_s)
    if pair.gcs is not None:
        pair.gcs.rotate(paths.tlog)
    recording = _start_recording(pair, paths, cfg)
    try:
        reset_t = prepare(pair, start, cfg.condition, cfg)
        mon.t0_s = reset_t
        outcome = watch(pair, start, reset_t, mon, cfg, stop)
    except ChildError as exc:
        outcome, mon.reason = (Outcome.CHILD_EXITED if pair.dead_child() else Outcome.HUNG), str(exc)
    except LinkError as exc:
        dead = pair.dead_child()
        outcome, mon.reason = (Outcome.CHILD_EXITED, dead) if dead else (Outcome.ERROR, str(exc))
    finally:
        if pair.gcs is not None:
            pair.gcs.rotate(None)
        if recording is not None:
            recording.close()
        paths.truth_csv.parent.mkdir(parents=True, exist_ok=True)
        paths.truth_csv.write_text("\n".join([CSV_HEADER, *mon.rows]) + "\n")
    return _result(start, outcome, mon, cfg, paths, pair.worker, time.monotonic() - wall0, rel_to)


def _start_recording(pair: Pair, paths: TrialPaths, cfg: CampaignConfig):
    """With ``record``: the trial as a Foxglove MCAP beside its tlog (``recording.mcap``)."""
    if not cfg.record or pair.link is None:
        return None
    from groundstation.recording import McapRecording  # foxglove only when recording

    return McapRecording(pair.link.session, pair.keys, paths.tlog.with_name("recording.mcap"))


def _result(
    start: TrialStart,
    outcome: Outcome,
    mon: TrialMonitor,
    cfg: CampaignConfig,
    paths: TrialPaths,
    worker: int,
    wall_s: float,
    rel_to: Path,
) -> TrialResult:
    last = mon.last
    err = final_error(last.pos_ned_m, last.pad_ned_m, cfg.scoring) if last is not None else None
    ok = (
        err is not None
        and outcome not in RESTART_OUTCOMES
        and outcome != Outcome.CRASHED
        and is_success(err, cfg.scoring)
    )
    rel_pos = None
    if last is not None:
        rel_pos = tuple(float(last.pos_ned_m[i] - last.pad_ned_m[i]) for i in range(3))
    reason = mon.reason
    if reason is None and outcome == Outcome.LANDED and not ok and err is not None:
        reason = f"landed {err.xy_m:.2f} m from the pad centre, {err.z_m:+.2f} m above it"
    return TrialResult(
        index=start.index,
        sim_seed=start.sim_seed,
        start_ned_m=start.start_ned_m,
        yaw_deg=start.yaw_deg,
        outcome=outcome.value,
        success=ok,
        reason=reason,
        final_pos_ned_m=rel_pos,  # type: ignore[arg-type]
        final_error_xy_m=None if err is None else err.xy_m,
        final_error_z_m=None if err is None else err.z_m,
        touchdown_speed_m_s=mon.touchdown_speed_m_s,
        max_tilt_deg=mon.max_tilt_deg if last else None,
        duration_s=mon.duration_s,
        wall_time_s=wall_s,
        worker=worker,
        truth_csv=str(paths.truth_csv.relative_to(rel_to)),
        tlog=str(paths.tlog.relative_to(rel_to)),
    )


def probe_confidence(pair: Pair, cfg: CampaignConfig, stop: threading.Event) -> dict[str, Any]:
    """Detector confidence from the extreme start: command land there and read companion/status
    over the first ``duration_sim_s`` of sim time (the vehicle has barely moved by then)."""
    assert pair.link is not None
    p = cfg.probe
    start = TrialStart(index=-1, start_ned_m=p.start_ned_m, yaw_deg=cfg.start.yaw_deg, sim_seed=cfg.seed)
    t0 = prepare(pair, start, cfg.condition, cfg)
    pair.link.start_status_log()
    deadline = time.monotonic() + cfg.trial.hung_wall_s
    while time.monotonic() < deadline and not stop.is_set():
        try:
            s = pair.link.truth.get(timeout=0.1)
        except queue.Empty:
            continue
        if t0 is None and _near_start(s, start):  # a SITL that did not report the reset time
            t0 = s.t_s
        if t0 is not None and s.t_s - t0 >= p.duration_sim_s:
            break
    statuses = pair.link.take_status_log()
    confs = [st.confidence if st.confidence is not None else 0.0 for st in statuses]
    return {
        "start_ned_m": list(p.start_ned_m),
        "max": max(confs) if confs else 0.0,
        "mean": (sum(confs) / len(confs)) if confs else 0.0,
        "n_status": len(confs),
        "duration_sim_s": p.duration_sim_s,
    }
