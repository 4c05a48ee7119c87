"""A campaign: K worker threads, each owning one SITL+companion pair, pulling trials in index order.

Results are merged by trial index, so the report does not depend on which worker ran what. After
every trial the report is rewritten (atomically): a Ctrl-C, SIGTERM or even SIGKILL of the ground
station leaves a valid partial report. On a crashed, hung or refusing child the trial is recorded
as failed with its reason and the worker restarts its pair before the next trial. Ctrl-C/SIGTERM
kill every child at once and write the partial report.
"""

from __future__ import annotations

import logging
import queue
import shutil
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from groundstation.campaign.config import CampaignConfig
from groundstation.campaign.monitor import Outcome
from groundstation.campaign.pair import Pair
from groundstation.campaign.report import TrialResult, build_report, file_sha256, write_report
from groundstation.campaign.starts import TrialStart, trial_starts
from groundstation.campaign.trial import (
    RESTART_OUTCOMES,
    Interrupted,
    TrialPaths,
    probe_confidence,
    run_trial,
)
from groundstation.procs import ChildError

log = logging.getLogger(__name__)


@dataclass
class CampaignState:
    cfg: CampaignConfig
    out_dir: Path
    report_path: Path
    model_sha256: str | None
    results: dict[int, TrialResult] = field(default_factory=dict)
    probe: dict[str, Any] | None = None
    wall0: float = field(default_factory=time.monotonic)
    stop: threading.Event = field(default_factory=threading.Event)
    pairs: list[Pair] = field(default_factory=list)

    def report(self, complete: bool, plots: dict[str, str] | None = None) -> dict[str, Any]:
        return build_report(
            self.cfg, list(self.results.values()), time.monotonic() - self.wall0, complete,
            self.model_sha256, self.probe, plots, sum(p.start_failures for p in self.pairs),
        )


def _failed_start(start: TrialStart, worker: int, reason: str, wall_s: float) -> TrialResult:
    return TrialResult(
        index=start.index, sim_seed=start.sim_seed, start_ned_m=start.start_ned_m, yaw_deg=start.yaw_deg,
        outcome=Outcome.CHILD_EXITED.value, success=False, reason=reason, final_pos_ned_m=None,
        final_error_xy_m=None, final_error_z_m=None, touchdown_speed_m_s=None, max_tilt_deg=None,
        duration_s=0.0, wall_time_s=wall_s, worker=worker, truth_csv=None, tlog=None,
    )


def _start_pair(pair: Pair, cfg: CampaignConfig) -> None:
    """Start the pair, retrying ``start_retries`` times: a start-up failure is no trial's failure."""
    for attempt in range(cfg.processes.start_retries + 1):
        try:
            pair.start(with_companion=not cfg.processes.restart_companion_each_trial)
            return
        except ChildError as exc:
            if attempt == cfg.processes.start_retries:
                raise
            pair.start_failures += 1
            log.warning("worker %d: pair start failed (%s); retrying", pair.worker, exc)


def _recover(pair: Pair, cfg: CampaignConfig, res: TrialResult) -> bool:
    """After a failed trial: restart what failed. True when the whole pair must be started again.

    A companion that died while the SITL lives is simply replaced (with a companion per trial the
    next trial starts a fresh one anyway); a dead SITL, a hang or a refusal restarts the pair.
    """
    sitl_alive = pair.sitl is not None and pair.sitl.alive()
    companion_only = res.outcome == Outcome.CHILD_EXITED.value and sitl_alive
    log.warning("trial %d failed (%s): %s; restarting %s of worker %d", res.index, res.outcome, res.reason,
                "the companion" if companion_only else "the pair", pair.worker)
    if companion_only:
        pair.stop_companion()
        if not cfg.processes.restart_companion_each_trial:
            try:
                pair.start_companion()
            except ChildError as exc:
                log.warning("companion restart failed: %s; restarting the pair", exc)
                pair.stop()
                return True
        return False
    pair.stop()
    return True


def _worker(
    st: CampaignState, pair: Pair, todo: queue.Queue[TrialStart], done: queue.Queue[TrialResult | None]
) -> None:
    """Run trials until the queue is empty or the campaign stops; worker 0 then runs the probe."""
    needs_start = True
    try:
        while not st.stop.is_set():
            try:
                start = todo.get_nowait()
            except queue.Empty:
                break
            wall0 = time.monotonic()
            if needs_start:
                try:
                    _start_pair(pair, st.cfg)
                except ChildError as exc:
                    done.put(_failed_start(start, pair.worker, f"pair start failed: {exc}", time.monotonic() - wall0))
                    continue
                needs_start = False
            tdir = st.out_dir / "trials" / f"trial_{start.index:03d}"
            paths = TrialPaths(truth_csv=tdir / "truth.csv", tlog=tdir / "gcs.tlog")
            res = run_trial(pair, start, st.cfg, paths, st.stop, st.out_dir)
            if st.stop.is_set():
                break  # the children were killed under this trial: it is unfinished, not failed
            if Outcome(res.outcome) in RESTART_OUTCOMES:
                needs_start = _recover(pair, st.cfg, res)
            done.put(res)
        if pair.worker == 0 and st.cfg.probe.enabled and not st.stop.is_set():
            if needs_start:
                _start_pair(pair, st.cfg)
            st.probe = probe_confidence(pair, st.cfg, st.stop)
    except Interrupted:
        pass
    except Exception as exc:  # a bug or a failed probe must not hang the campaign: log it and finish
        log.error("worker %d: %s: %s", pair.worker, type(exc).__name__, exc)
    finally:
        pair.stop()
        done.put(None)


def _pin_model(model: Path, out_dir: Path) -> str:
    """Copy the checkpoint (file or ensemble folder) under ``out_dir``: every trial's fresh companion
    then loads the same bytes, even if the source is rebuilt while the campaign runs."""
    dest = out_dir / "model" / model.name
    if dest.is_dir():
        shutil.rmtree(dest)
    elif dest.exists():
        dest.unlink()
    dest.parent.mkdir(parents=True, exist_ok=True)
    if model.is_dir():
        shutil.copytree(model, dest)
    else:
        shutil.copyfile(model, dest)
    return str(dest)


def _collect(
    st: CampaignState, done: queue.Queue[TrialResult | None], n_workers: int,
    on_result: Callable[[TrialResult, CampaignState], None] | None,
) -> None:
    """Merge results as they come (by trial index) and rewrite the report after each."""
    running = n_workers
    while running:
        try:
            res = done.get(timeout=0.5)
        except queue.Empty:
            continue
        if res is None:
            running -= 1
            continue
        st.results[res.index] = res
        write_report(st.report_path, st.report(complete=False))
        if on_result:
            on_result(res, st)


def _stop_all(st: CampaignState, threads: list[threading.Thread], done: queue.Queue[TrialResult | None]) -> None:
    """Ctrl-C/SIGTERM: kill every child at once, let the workers finish, keep what had finished."""
    log.warning("interrupted: stopping every child and writing the partial report")
    st.stop.set()
    for p in st.pairs:
        p.kill()
    for t in threads:
        t.join(10.0)
    while True:
        try:
            res = done.get_nowait()
        except queue.Empty:
            return
        if res is not None:
            st.results[res.index] = res


def run_campaign(
    cfg: CampaignConfig, report_path: Path, on_result: Callable[[TrialResult, CampaignState], None] | None = None
) -> dict[str, Any]:
    """Run the whole campaign; returns the final report (also written to ``report_path``).

    Raises KeyboardInterrupt (after writing the partial report) when interrupted."""
    from groundstation.campaign.plots import plot_campaign

    out_dir = Path(cfg.out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    model = _pin_model(Path(cfg.model), out_dir)
    st = CampaignState(cfg, out_dir, report_path, file_sha256(model))
    write_report(report_path, st.report(complete=False))
    todo: queue.Queue[TrialStart] = queue.Queue()
    for s in trial_starts(cfg.seed, cfg.trials, cfg.start):
        todo.put(s)
    done: queue.Queue[TrialResult | None] = queue.Queue()
    st.pairs = [Pair(cfg, w, out_dir, model) for w in range(min(cfg.workers, cfg.trials))]
    threads = [
        threading.Thread(target=_worker, args=(st, p, todo, done), name=f"worker{p.worker}", daemon=True)
        for p in st.pairs
    ]
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt) if _is_main_thread() else None
    interrupted = False
    try:
        for t in threads:
            t.start()
        _collect(st, done, len(threads), on_result)
    except KeyboardInterrupt:
        interrupted = True
        _stop_all(st, threads, done)
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
    complete = not interrupted and len(st.results) == cfg.trials
    plots = plot_campaign(st.report(complete), out_dir, cfg.scoring.rest_height_m)  # also with no trial flown
    report = st.report(complete, plots)
    write_report(report_path, report)
    if interrupted:
        raise KeyboardInterrupt
    return report


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _is_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()
