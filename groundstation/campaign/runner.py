"""A campaign: K workers, each owning one SITL+companion pair, flying trials highest start first.

Executors: local (a thread per worker in this process) or Ray (an actor per worker, anywhere on a
cluster: ``ray_executor``). Results are merged by trial index, so the report does not depend on which
worker ran what or in what order. After every trial the report is rewritten (atomically): a Ctrl-C,
SIGTERM or even SIGKILL of the ground station leaves a valid partial report, and ``resume`` flies only
the trials it lacks. On a crashed, hung or refusing child the trial is recorded as failed with its
reason and the worker restarts what failed before the next trial. Ctrl-C/SIGTERM kill every child at
once and write the partial report.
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
from groundstation.campaign.report import (
    ResumeError,
    TrialResult,
    build_report,
    file_sha256,
    flight_configs_sha256,
    load_resumable,
    write_report,
)
from groundstation.campaign.starts import TrialStart, trial_starts
from groundstation.campaign.trial import Interrupted
from groundstation.campaign.worker import TrialWorker
from groundstation.numerics import cpu_model
from msgs.profiling import name_os_thread
from msgs.provenance import code_version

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
    workers: list[Any] = field(default_factory=list)  # TrialWorker, or the Ray executor's handles

    wall_before_s: float = 0.0  # wall time of the runs this one resumes
    provenance: dict[str, Any] = field(default_factory=dict)  # flight_configs_sha256, code_versions
    _probe_claimed: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def claim_probe(self) -> bool:
        """True for the one worker that runs the confidence probe (the first to run out of trials)."""
        with self._lock:
            claimed, self._probe_claimed = self._probe_claimed, True
            return not claimed

    def report(self, complete: bool, plots: dict[str, str] | None = None) -> dict[str, Any]:
        return build_report(
            self.cfg,
            list(self.results.values()),
            self.wall_before_s + time.monotonic() - self.wall0,
            complete,
            self.model_sha256,
            self.probe,
            plots,
            sum(w.start_failures for w in self.workers),
            [s for w in self.workers for s in w.startups],
            [a for w in self.workers for a in w.lost_attempts],
            self.provenance,
        )


def _worker(
    st: CampaignState, tw: TrialWorker, todo: queue.Queue[TrialStart], done: queue.Queue[TrialResult | None]
) -> None:
    """Run trials until the queue is empty or the campaign stops; the first worker out of trials then
    runs the probe."""
    name_os_thread(f"gs-worker{tw.pair.worker}")
    try:
        while not st.stop.is_set():
            try:
                start = todo.get_nowait()
            except queue.Empty:
                break
            res = tw.run(start)
            if res is None:
                break  # the children were killed under this trial: it is unfinished, not failed
            done.put(res)
        if st.cfg.probe.enabled and not st.stop.is_set() and st.claim_probe():
            st.probe = tw.probe()  # the first worker out of trials: the others are still flying theirs
    except Interrupted:
        pass
    except Exception as exc:  # a bug or a failed probe must not hang the campaign: log it and finish
        log.error("worker %d: %s: %s", tw.pair.worker, type(exc).__name__, exc)
    finally:
        tw.close()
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
    st: CampaignState,
    done: queue.Queue[TrialResult | None],
    n_workers: int,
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


def _stop_all(
    st: CampaignState, threads: list[threading.Thread], done: queue.Queue[TrialResult | None]
) -> None:
    """Ctrl-C/SIGTERM: kill every child at once, let the workers finish, keep what had finished."""
    log.warning("interrupted: stopping every child and writing the partial report")
    st.stop.set()
    for w in st.workers:
        w.kill()
    for t in threads:
        t.join(10.0)
    while True:
        try:
            res = done.get_nowait()
        except queue.Empty:
            return
        if res is not None:
            st.results[res.index] = res


def schedule(starts: list[TrialStart], done: set[int], order: str = "highest_first") -> list[TrialStart]:
    """The trials still to fly, by default highest start first: a trial's length grows with its height
    (descent is speed-limited), so the long ones go first and the pairs finish together instead of one
    flying the last long trial alone. Results are merged by index, so the order changes no result."""
    todo = [s for s in starts if s.index not in done]
    return sorted(todo, key=lambda s: (s.start_ned_m[2], s.index)) if order == "highest_first" else todo


def run_campaign(
    cfg: CampaignConfig,
    report_path: Path,
    on_result: Callable[[TrialResult, CampaignState], None] | None = None,
    resume: bool = False,
    executor: str = "local",
    address: str | None = None,
) -> dict[str, Any]:
    """Run the whole campaign; returns the final report (also written to ``report_path``).

    ``executor``: "local" (a thread per pair here) or "ray" (an actor per pair on the Ray cluster at
    ``address``, or a private local one). ``resume``: keep the finished trials of the report at ``report_path`` (same settings, refused
    otherwise with ResumeError) and fly only the others. Raises KeyboardInterrupt (after writing the
    partial report) when interrupted."""
    from groundstation.campaign.plots import plot_campaign

    out_dir = Path(cfg.out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    earlier = load_resumable(report_path, cfg) if resume else None
    model = _pin_model(Path(cfg.model), out_dir)
    st = CampaignState(cfg, out_dir, report_path, file_sha256(model))
    if earlier is not None:
        if earlier.model_sha256 != st.model_sha256:
            raise ResumeError(
                f"{report_path}: flown with model sha256 {earlier.model_sha256}, {cfg.model} is {st.model_sha256}"
            )
        st.results, st.wall_before_s = dict(earlier.results), earlier.wall_time_s
        log.info("resuming %s: %d of %d trials done", report_path, len(st.results), cfg.trials)
    code = code_version()
    versions = earlier.code_versions if earlier is not None else []
    if versions and code != {k: versions[-1].get(k) for k in code}:
        log.warning("%s: resumed with other code (%s) than its last run (%s); report.json lists both",
                    report_path, code, versions[-1])  # fmt: skip
    # the host too: a lockstep trial is bit-identical on the same CPU kernel path, not across CPUs
    version = {**code, "cpu": cpu_model(), "trials_before": len(st.results)}
    st.provenance = {
        "flight_configs_sha256": flight_configs_sha256(cfg),
        "code_versions": [*versions, version],
    }
    write_report(report_path, st.report(complete=False))
    starts = schedule(trial_starts(cfg.seed, cfg.trials, cfg.start), set(st.results), cfg.order)
    old_term = signal.signal(signal.SIGTERM, _raise_interrupt) if _is_main_thread() else None
    try:
        if executor == "ray":
            from groundstation.campaign.ray_executor import fly_ray

            interrupted = fly_ray(st, starts, model, on_result, address)
        else:
            interrupted = _fly_local(st, starts, model, on_result)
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


def _fly_local(
    st: CampaignState,
    starts: list[TrialStart],
    model: str,
    on_result: Callable[[TrialResult, CampaignState], None] | None,
) -> bool:
    """The local executor: a thread per worker, each with its own pair; True if interrupted."""
    todo: queue.Queue[TrialStart] = queue.Queue()
    for s in starts:
        todo.put(s)
    done: queue.Queue[TrialResult | None] = queue.Queue()
    n_pairs = min(st.cfg.worker_count(), max(len(starts), 1))
    st.workers = [TrialWorker(st.cfg, w, st.out_dir, model, st.stop) for w in range(n_pairs)]
    threads = [
        threading.Thread(
            target=_worker, args=(st, tw, todo, done), name=f"worker{tw.pair.worker}", daemon=True
        )
        for tw in st.workers
    ]
    try:
        for t in threads:
            t.start()
        _collect(st, done, len(threads), on_result)
    except KeyboardInterrupt:
        _stop_all(st, threads, done)
        return True
    return False


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _is_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()
