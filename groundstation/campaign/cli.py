"""``python -m groundstation campaign``: run a landing campaign, print the table, write the report.

Exit status (docs/cli.md): 0 the campaign finished (whatever its success rate: that is the result),
2 input refused before anything started, 3 no trial could be flown (every one ended on a child or
infrastructure failure), 130 interrupted (the partial report is still written).
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

import yaml

from groundstation.campaign.config import CampaignConfig, load_campaign_config
from groundstation.campaign.progress import CampaignProgress, print_summary
from msgs.cli import UsageError, config_refusal
from msgs.config import ConfigError
from msgs.profiling import name_os_thread

log = logging.getLogger(__name__)


def workers_arg(text: str) -> int | str:
    """``--workers``: a whole number or 'auto' (the range is the config's to check)."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number or 'auto', got {text!r}") from None


def build_parser(prog: str = "python -m groundstation campaign") -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=prog, description="Landing campaign scored from ground truth.")
    ap.add_argument("--config", help="campaign YAML (default configs/campaign.yaml)")
    ap.add_argument("--trials", type=int)
    ap.add_argument("--condition")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--model", help="detector checkpoint for the companion")
    ap.add_argument(
        "--workers",
        type=workers_arg,
        help="parallel SITL+companion pairs, or 'auto' (default: one per CPU core)",
    )
    ap.add_argument("--clock", choices=["realtime", "lockstep"])
    ap.add_argument("--out", dest="out_dir", help="folder for logs, truth CSVs, .tlogs, plots")
    ap.add_argument("--report", help="report JSON (default OUT/report.json)")
    ap.add_argument("--no-progress", action="store_true", help="log lines instead of a live display")
    ap.add_argument("--record", action="store_true", default=None,
                    help="write each trial as a Foxglove MCAP: trials/trial_NNN/recording.mcap")  # fmt: skip
    ap.add_argument(
        "--resume",
        action="store_true",
        help="continue the campaign whose report is at --report/--out: keep its finished trials, fly the rest "
        "(refused if it was flown with settings that change results)",
    )
    ap.add_argument("--executor", choices=["local", "ray"], default="local",
                    help="local: worker threads here; ray: one Ray actor per pair (see --address)")  # fmt: skip
    ap.add_argument("--address", default=None, metavar="HOST:PORT",
                    help="Ray cluster to join (default: a private local Ray)")  # fmt: skip
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override any config field, dotted, YAML value (e.g. trial.timeout_sim_s=60)",
    )
    ap.add_argument("-v", "--verbose", action="store_true")
    return ap


def overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    over: dict[str, Any] = {
        k: getattr(args, k) for k in ("trials", "condition", "seed", "model", "workers", "clock", "out_dir")
    }
    if args.no_progress:
        over["progress"] = False
    if getattr(args, "record", None) is not None:
        over["record"] = args.record
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE")
        over[key.strip()] = yaml.safe_load(value)
    return over


def run(
    cfg: CampaignConfig,
    report_path: Path,
    resume: bool = False,
    executor: str = "local",
    address: str | None = None,
) -> int:
    from groundstation.campaign.runner import run_campaign

    with CampaignProgress(cfg) as progress:
        try:
            report = run_campaign(
                cfg, report_path, on_result=progress.update, resume=resume, executor=executor, address=address
            )
        except KeyboardInterrupt:
            progress.close()
            print(f"interrupted: partial report in {report_path}", file=sys.stderr)
            return 130
    print_summary(report, report_path, Path(cfg.out_dir))
    return exit_status(report)


INFRA_OUTCOMES = ("child_exited", "hung", "error")  # monitor.Outcome values that are not a landing's


def exit_status(report: dict[str, Any]) -> int:
    """0 when at least one trial flew to a landing outcome; 3 when every trial failed on infrastructure."""
    rows = report.get("trials") or []
    return 3 if not rows or all(r.get("outcome") in INFRA_OUTCOMES for r in rows) else 0


def main(argv: list[str] | None = None) -> int:
    name_os_thread("gs-main")
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    from groundstation.validate import CAMPAIGN_FLAGS, campaign_set_keys, check_campaign

    campaign_set_keys(args.set)  # unknown keys: the nearest valid ones (msgs.cli.guard prints, exits 2)
    try:
        cfg = load_campaign_config(args.config, overrides_from_args(args))
    except ConfigError as exc:
        raise config_refusal(exc, CAMPAIGN_FLAGS) from None
    report_path = Path(args.report) if args.report else Path(cfg.out_dir) / "report.json"
    check_campaign(cfg, str(report_path))
    if args.resume:
        from groundstation.campaign.report import ResumeError, load_resumable

        try:
            load_resumable(report_path, cfg)
        except ResumeError as exc:
            raise UsageError(
                "--resume", str(report_path), "a report flown with these settings", str(exc)
            ) from None
    return run(cfg, report_path, resume=args.resume, executor=args.executor, address=args.address)
