"""``python -m groundstation launch``: start a SITL and a companion, land once, report, plot.

The same machinery as a campaign trial (fresh free ports, pause/reset/land/resume, truth scoring),
for one chosen start. Report keys: ``success``, ``final_error_xy_m``, ``final_error_z_m``,
``duration_s`` (sim), ``outcome``, ``reason``, plus the trial row and the plot paths.

Exit status (docs/cli.md): 0 landed within the success radius, 1 the landing failed (timeout, crash,
outside the radius), 2 input refused before anything started, 3 a child or infrastructure failure,
130 interrupted.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from pathlib import Path
from typing import Any

from groundstation.campaign.cli import INFRA_OUTCOMES, overrides_from_args
from groundstation.campaign.config import CampaignConfig, load_campaign_config
from groundstation.campaign.pair import Pair
from groundstation.campaign.report import build_report, file_sha256, write_report
from groundstation.campaign.starts import TrialStart
from groundstation.campaign.trial import Interrupted, TrialPaths, run_trial
from groundstation.procs import ChildError
from msgs.cli import ExitCode, config_refusal, one_line
from msgs.config import ConfigError

log = logging.getLogger(__name__)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m groundstation launch", description="Start a pair and land once."
    )
    ap.add_argument("--config", help="campaign YAML for limits and scoring (default configs/campaign.yaml)")
    ap.add_argument("--condition")
    ap.add_argument(
        "--start-ned",
        nargs=3,
        type=float,
        metavar=("N", "E", "D"),
        default=(8.0, 0.0, -30.0),
        help="start relative to the pad, m (default 8 0 -30)",
    )
    ap.add_argument("--yaw-deg", type=float, default=0.0)
    ap.add_argument("--seed", type=int, help="sim seed (wind, turbulence)")
    ap.add_argument("--clock", choices=["realtime", "lockstep"])
    ap.add_argument("--model")
    ap.add_argument("--out", dest="out_dir", default="out/launch")
    ap.add_argument("--report", help="report JSON (default OUT/launch.json)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--record", action=argparse.BooleanOptionalAction, default=True,
                    help="write the landing as a Foxglove MCAP, OUT/recording.mcap (default on)")  # fmt: skip
    ap.add_argument("-v", "--verbose", action="store_true")
    ap.add_argument("--external-autopilot", action="store_true",
                    help="fly an external autopilot over MAVLink instead (see python -m groundstation.external -h)")  # fmt: skip
    return ap


def launch(
    cfg: CampaignConfig, start: TrialStart, report_path: Path, stop: threading.Event
) -> dict[str, Any]:
    """Run one landing on a fresh pair and write the report; the pair is always stopped."""
    from groundstation.campaign.plots import plot_campaign

    out = Path(cfg.out_dir).resolve()
    model = str(Path(cfg.model).resolve())
    pair = Pair(cfg, 0, out, model)
    wall0 = time.monotonic()
    try:
        pair.start(with_companion=not cfg.processes.restart_companion_each_trial)
        print(f"zenoh: tcp/127.0.0.1:{pair.zenoh_port} (watch: python -m groundstation view --live "
              f"--zenoh-connect tcp/127.0.0.1:{pair.zenoh_port})", flush=True)  # fmt: skip
        res = run_trial(pair, start, cfg, TrialPaths(out / "truth.csv", out / "gcs.tlog"), stop, out)
    finally:
        pair.stop()
    rep = build_report(cfg, [res], time.monotonic() - wall0, True, file_sha256(model))
    rep["plots"] = plot_campaign(rep, out, cfg.scoring.rest_height_m)
    report = {
        "success": res.success,
        "final_error_xy_m": res.final_error_xy_m,
        "final_error_z_m": res.final_error_z_m,
        "duration_s": res.duration_s,
        "outcome": res.outcome,
        "reason": res.reason,
        "wall_time_s": rep["wall_time_s"],
        "trial": res.row(),
        "plots": rep["plots"],
        "recording": "recording.mcap" if cfg.record else None,
        "condition": cfg.condition,
        "clock": cfg.clock.value,
        "model": cfg.model,
        "model_sha256": rep["model_sha256"],
    }
    write_report(report_path, report)
    return report


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--external-autopilot" in argv:  # hardware in the loop: no SITL here (groundstation/external)
        from groundstation.external.cli import main as external_main

        return external_main(argv)
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    args.trials, args.workers, args.no_progress = 1, 1, True
    from groundstation.validate import CAMPAIGN_FLAGS, campaign_set_keys, check_campaign, check_start_ned

    campaign_set_keys(args.set)
    try:
        cfg = load_campaign_config(args.config, {**overrides_from_args(args), "probe.enabled": False})
    except ConfigError as exc:
        raise config_refusal(exc, CAMPAIGN_FLAGS) from None
    report_path = Path(args.report) if args.report else Path(cfg.out_dir) / "launch.json"
    check_campaign(cfg, str(report_path))
    check_start_ned("--start-ned", args.start_ned)
    start = TrialStart(0, tuple(args.start_ned), args.yaw_deg, cfg.seed if args.seed is None else args.seed)  # type: ignore[arg-type]
    stop = threading.Event()
    try:
        rep = launch(cfg, start, report_path, stop)
    except ChildError as exc:
        print(f"launch: {one_line(exc)}", file=sys.stderr)
        return ExitCode.INFRA
    except (KeyboardInterrupt, Interrupted):
        stop.set()
        print("launch: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    err = (
        "-"
        if rep["final_error_xy_m"] is None
        else f"{rep['final_error_xy_m']:.2f} m xy, {rep['final_error_z_m']:+.2f} m z"
    )
    print(
        f"{rep['outcome']}: success={rep['success']} error {err}, {rep['duration_s']:.1f} s sim, "
        f"{rep['wall_time_s']:.1f} s wall" + (f" ({rep['reason']})" if rep["reason"] else "")
    )
    for name, rel in rep["plots"].items():
        print(f"plot {name}: {Path(cfg.out_dir) / rel}")
    if rep["recording"]:
        print(f"recording: {Path(cfg.out_dir) / rep['recording']}")
    print(f"report: {report_path}")
    if rep["outcome"] in INFRA_OUTCOMES:
        return ExitCode.INFRA
    return ExitCode.OK if rep["success"] else ExitCode.FAILED
