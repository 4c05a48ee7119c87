"""What a person sees: a rich progress bar with the running success rate, and the summary table."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from groundstation.campaign.config import CampaignConfig

log = logging.getLogger(__name__)


class CampaignProgress:
    """Live display on stderr (a plain log line per trial when disabled or not a terminal)."""

    def __init__(self, cfg: CampaignConfig):
        self.cfg = cfg
        self.live = cfg.progress and sys.stderr.isatty()
        self._progress: Progress | None = None
        self._task = None

    def __enter__(self) -> CampaignProgress:
        if self.live:
            self._progress = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"),
                TimeElapsedColumn(),
                console=Console(stderr=True),
            )
            self._progress.start()
            self._task = self._progress.add_task(
                f"campaign {self.cfg.condition}", total=self.cfg.trials, rate="success -"
            )
        return self

    def update(self, res: Any, state: Any) -> None:
        n = len(state.results)
        ok = sum(r.success for r in state.results.values())
        rate = f"success {ok}/{n} ({100.0 * ok / n:.0f}%)"
        if self._progress is not None and self._task is not None:
            self._progress.update(self._task, completed=n, rate=rate)
        else:
            err = "-" if res.final_error_xy_m is None else f"{res.final_error_xy_m:.2f} m"
            print(f"trial {res.index}: {res.outcome} err_xy {err} | {rate}", file=sys.stderr, flush=True)

    def close(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None

    def __exit__(self, *exc: object) -> None:
        self.close()


def _fmt(v: float | None, unit: str = "", digits: int = 2) -> str:
    return "-" if v is None else f"{v:.{digits}f}{unit}"


def summary_table(report: dict[str, Any]) -> Table:
    t = Table(title=f"campaign {report['condition']}, seed {report['seed']}, {report['clock']}")
    for col in (
        "trial",
        "start N,E,D m",
        "outcome",
        "ok",
        "err xy m",
        "err z m",
        "touch m/s",
        "sim s",
        "reason",
    ):
        t.add_column(col)
    for r in report["trials"]:
        n, e, d = r["start_ned_m"]
        t.add_row(
            str(r["index"]),
            f"{n:.1f},{e:.1f},{d:.1f}",
            r["outcome"],
            "yes" if r["success"] else "no",
            _fmt(r["final_error_xy_m"]),
            _fmt(r["final_error_z_m"]),
            _fmt(r["touchdown_speed_m_s"]),
            _fmt(r["duration_s"], digits=1),
            (r["reason"] or "")[:60],
        )
    return t


def print_summary(report: dict[str, Any], report_path: Path, out_dir: Path | None = None) -> None:
    """The table and the paths of the files written: plots are relative to the campaign's ``out_dir``
    (the report may be written elsewhere with --report)."""
    con = Console(width=160)
    con.print(summary_table(report))
    lo, hi = report["ci95"]
    conf = report.get("extreme_start_confidence") or {}
    con.print(
        f"success {report['successes']}/{report['trials_done']} = {report['success_rate']:.0%} "
        f"(Wilson 95% {lo:.0%}-{hi:.0%}); sim {report['sim_time_s']:.1f} s, wall {report['wall_time_s']:.1f} s, "
        f"speedup {report['speedup']:.1f}x; confidence at {conf.get('start_ned_m', '-')}: "
        f"{_fmt(conf.get('max'))}"
    )
    ups = report.get("startups") or []
    if ups:
        walls = [u["wall_s"] for u in ups]
        con.print(
            f"{report.get('workers', len(ups))} pair(s); start-up paid once per pair start ({len(ups)} starts): "
            f"{min(walls):.1f}-{max(walls):.1f} s wall each, {report.get('startup_wall_s', sum(walls)):.1f} s in all"
        )
    out = report_path.parent if out_dir is None else out_dir
    for name, rel in report.get("plots", {}).items():
        con.print(f"plot {name}: {out / rel}")
    if not report.get("plots"):
        con.print(f"plots: none ({report.get('plots_note') or 'no trial finished'})")
    con.print(f"report: {report_path}")
