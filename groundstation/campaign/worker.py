"""One campaign worker: a SITL + companion pair and what happens around each of its trials.

Used alike by the local executor (a thread per worker) and the Ray executor (an actor per worker): the
pair is started on demand (start-up failures retried, and a trial that cannot get a pair fails as
``child_exited`` with the reason), and after a failed trial only what failed is restarted.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any

from groundstation.campaign.config import CampaignConfig
from groundstation.campaign.monitor import Outcome
from groundstation.campaign.pair import Pair
from groundstation.campaign.report import TrialResult
from groundstation.campaign.starts import TrialStart
from groundstation.campaign.trial import (
    RESTART_OUTCOMES,
    Interrupted,
    TrialPaths,
    probe_confidence,
    run_trial,
)
from groundstation.procs import ChildError

log = logging.getLogger(__name__)


class TrialWorker:
    """Worker ``worker`` of a campaign: its pair, started when a trial needs it, and its trials."""

    def __init__(self, cfg: CampaignConfig, worker: int, out_dir: Path, model: str, stop: threading.Event):
        self.cfg, self.out_dir, self.stop = cfg, out_dir, stop
        self.pair = Pair(cfg, worker, out_dir, model)
        self.needs_start = True
        self.lost_attempts: list[dict[str, Any]] = []  # each try lost to infrastructure, then flown again

    def run(self, start: TrialStart) -> TrialResult | None:
        """Fly one trial and score it; None when the campaign stopped under it (unfinished, not failed).
        A trial lost to infrastructure in flight (a child exited, hung or errored) is flown again, up to
        ``trial.infra_retries`` times, once what failed has restarted (a pair that cannot start at all
        has had its own start-up retries and fails the trial at once)."""
        retries = self.cfg.trial.infra_retries
        for attempt in range(retries + 1):
            res, flew = self._fly(start)
            if res is None or not flew or Outcome(res.outcome) not in RESTART_OUTCOMES:
                return res
            self.needs_start = _recover(self.pair, self.cfg, res)
            if attempt < retries:
                self.lost_attempts.append({
                    "trial": start.index, "attempt": attempt, "worker": self.pair.worker, "outcome": res.outcome,
                    "reason": res.reason, "sim_s": res.duration_s, "wall_s": res.wall_time_s,
                })  # fmt: skip
                log.warning("trial %d lost to infrastructure (%s); flying it again (retry %d of %d)",
                            start.index, res.outcome, attempt + 1, retries)  # fmt: skip
        return res

    def _fly(self, start: TrialStart) -> tuple[TrialResult | None, bool]:
        """(result, whether the trial flew): the pair started if need be, then the trial."""
        wall0 = time.monotonic()
        if self.needs_start:
            try:
                _start_pair(self.pair, self.cfg)
            except ChildError as exc:
                reason = f"pair start failed: {exc}"
                return _failed_start(start, self.pair.worker, reason, time.monotonic() - wall0), False
            self.needs_start = False
        tdir = self.out_dir / "trials" / f"trial_{start.index:03d}"
        paths = TrialPaths(truth_csv=tdir / "truth.csv", tlog=tdir / "gcs.tlog")
        try:
            res = run_trial(self.pair, start, self.cfg, paths, self.stop, self.out_dir)
        except Interrupted:
            return None, False
        if self.stop.is_set():
            return None, False
        return res, True

    def probe(self) -> dict[str, Any]:
        """The paper's confidence probe on this worker's pair (started if need be)."""
        if self.needs_start:
            _start_pair(self.pair, self.cfg)
            self.needs_start = False
        return probe_confidence(self.pair, self.cfg, self.stop)

    @property
    def trial_retries(self) -> int:
        """Trials flown again after an infrastructure failure."""
        return len(self.lost_attempts)

    @property
    def start_failures(self) -> int:
        return self.pair.start_failures

    @property
    def startups(self) -> list[dict[str, Any]]:
        return list(self.pair.startups)

    def close(self) -> None:
        self.pair.stop()

    def kill(self) -> None:
        """Stop now (any thread): the running trial is abandoned and both children are killed."""
        self.stop.set()
        self.pair.kill()


def _failed_start(start: TrialStart, worker: int, reason: str, wall_s: float) -> TrialResult:
    return TrialResult(
        index=start.index,
        sim_seed=start.sim_seed,
        start_ned_m=start.start_ned_m,
        yaw_deg=start.yaw_deg,
        outcome=Outcome.CHILD_EXITED.value,
        success=False,
        reason=reason,
        final_pos_ned_m=None,
        final_error_xy_m=None,
        final_error_z_m=None,
        touchdown_speed_m_s=None,
        max_tilt_deg=None,
        duration_s=0.0,
        wall_time_s=wall_s,
        worker=worker,
        truth_csv=None,
        tlog=None,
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
    log.warning(
        "trial %d failed (%s): %s; restarting %s of worker %d",
        res.index,
        res.outcome,
        res.reason,
        "the companion" if companion_only else "the pair",
        pair.worker,
    )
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
