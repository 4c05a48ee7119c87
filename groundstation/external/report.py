"""The report of a run against an external autopilot: the campaign report schema
(``vtol-campaign-report/1``, ``groundstation/campaign/report.py``: Wilson interval, outcomes, mean errors,
rows) and its plots, written atomically after every trial, plus an ``external`` section (the link, the
stop reason, the autopilot's STATUSTEXT) and per-row extras (the ground reference, the positioning time,
the STATUSTEXT during that trial).

Positions in rows and truth CSVs are in the ground frame: local NED with z measured from the take-off
ground's surface (``scoring.in_ground_frame``), so plots and errors read as for a SITL campaign.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from groundstation.campaign.config import CampaignConfig, ProbeConfig, StartConfig, TrialConfig
from groundstation.campaign.monitor import CSV_HEADER, TrialMonitor
from groundstation.campaign.plots import plot_campaign
from groundstation.campaign.report import TrialResult, build_report, file_sha256, write_report
from groundstation.campaign.scoring import FinalError
from groundstation.external.config import ExternalConfig
from groundstation.external.gcs import GcsLink
from msgs import ClockMode

log = logging.getLogger(__name__)
STATUSTEXT_KEPT = 100


def campaign_view(cfg: ExternalConfig, out: Path) -> CampaignConfig:
    """The campaign config this run reads as (one worker, realtime, no probe)."""
    return CampaignConfig(
        trials=cfg.trials, condition=cfg.condition, seed=cfg.seed, workers=1, clock=ClockMode.REALTIME,
        model=cfg.model, out_dir=str(out), first_instance=cfg.instance, progress=False,
        start=cfg.starts or StartConfig(), scoring=cfg.scoring,
        trial=TrialConfig(timeout_sim_s=cfg.land_timeout_s), probe=ProbeConfig(enabled=False),
    )  # fmt: skip


class ExternalReport:
    def __init__(self, cfg: ExternalConfig, out: Path, path: Path, link: GcsLink) -> None:
        self.cfg, self.out, self.path, self.link = cfg, out, path, link
        self.ccfg = campaign_view(cfg, out)
        self.model_sha256 = file_sha256(cfg.model)
        self.rows: list[TrialResult] = []
        self.extras: list[dict[str, Any]] = []
        self.stop_reason: str | None = None
        self.plots: dict[str, str] = {}
        self.report: dict[str, Any] = {}
        self._wall0 = self._trial_wall0 = time.monotonic()

    @property
    def last_outcome(self) -> str | None:
        return self.rows[-1].outcome if self.rows else None

    @property
    def last_success(self) -> bool:
        return bool(self.rows and self.rows[-1].success)

    def add(self, index: int, start, yaw_deg: float, outcome: str, success: bool, reason: str | None,
            mon: TrialMonitor | None, err: FinalError | None, flight, positioning_s: float | None,
            wall_s: float) -> None:  # fmt: skip
        csv = None
        if mon is not None and mon.rows:
            p = self.out / "trials" / f"trial_{index:03d}.csv"
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text("\n".join([CSV_HEADER, *mon.rows]) + "\n")
            csv = str(p.relative_to(self.out))
        last = mon.last if mon is not None else None
        self.rows.append(TrialResult(
            index=index, sim_seed=self.cfg.seed, start_ned_m=tuple(start), yaw_deg=float(yaw_deg),
            outcome=outcome, success=bool(success), reason=reason,
            final_pos_ned_m=None if last is None else tuple(last.pos_ned_m),
            final_error_xy_m=None if err is None else err.xy_m, final_error_z_m=None if err is None else err.z_m,
            touchdown_speed_m_s=None if mon is None else mon.touchdown_speed_m_s,
            max_tilt_deg=None if mon is None or mon.last is None else mon.max_tilt_deg,
            duration_s=0.0 if mon is None else mon.duration_s, wall_time_s=wall_s, worker=0, truth_csv=csv,
            tlog=None,
        ))  # fmt: skip
        g = flight.ground
        self.extras.append({
            "ground_local_z_m": None if g is None else g.z_m,
            "ground_local_ned_m": None if g is None else list(g.pos_ned_m),
            "positioning_wall_s": positioning_s,
            "companion_phase": flight.vlink.status.phase.value if flight.vlink.status else None,
            "statustexts": self.link.texts_since(self._trial_wall0)[-20:],
        })  # fmt: skip
        self._trial_wall0 = time.monotonic()

    def write(self, plots: bool = False) -> None:
        """Rebuild and write the report atomically (and, ``plots``, the plots first when there are rows)."""
        complete = len(self.rows) == self.cfg.trials
        if plots and self.rows:
            try:
                self.plots = plot_campaign(self._build(complete), self.out, self.cfg.scoring.rest_height_m)
            except Exception:  # a plot must never cost the report
                log.exception("plots failed")
        self.report = self._build(complete)
        write_report(self.path, self.report)

    def _build(self, complete: bool) -> dict[str, Any]:
        rep = build_report(self.ccfg, self.rows, time.monotonic() - self._wall0, complete, self.model_sha256,
                           plots=self.plots)  # fmt: skip
        for row, extra in zip(rep["trials"], self.extras, strict=True):
            row.update(extra)
        rep["external"] = {
            "gcs_link": dict(self.link.counts),
            "stop_reason": self.stop_reason,
            "pad_offset_ned_m": list(self.cfg.pad_offset_ned_m),
            "rest_height_m": self.cfg.scoring.rest_height_m,
            "scored_from": "the autopilot's own estimate; z from the ground at rest before each take-off",
            "statustexts": self.link.texts_since(-float("inf"))[-STATUSTEXT_KEPT:],
        }
        return rep
