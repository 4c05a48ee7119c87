"""``python -m groundstation demo`` (``make demo``): a short campaign by day and by night with the
shipped model, printing each table and the paths of its plots and report.

Defaults are a few trials per condition so it finishes in minutes on two cores; flags change them.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from companion.config import DEFAULT_MODEL
from groundstation.campaign.cli import run, workers_arg
from groundstation.campaign.config import load_campaign_config
from msgs.cli import config_refusal
from msgs.config import ConfigError

log = logging.getLogger(__name__)

DEFAULT_CONDITIONS = ("day", "night")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m groundstation demo", description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=2, help="trials per condition (default 2)")
    ap.add_argument("--conditions", nargs="+", default=list(DEFAULT_CONDITIONS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=workers_arg, default="auto", help="pairs per campaign (default: auto)")
    ap.add_argument("--model", default=DEFAULT_MODEL)
    ap.add_argument("--out", default="out/demo")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from groundstation.validate import check_campaign, check_conditions

    check_conditions("--conditions", args.conditions)
    rc = 0
    for cond in args.conditions:
        out = Path(args.out) / cond
        try:
            cfg = load_campaign_config(
                None,
                {
                    "trials": args.trials,
                    "condition": cond,
                    "seed": args.seed,
                    "workers": args.workers,
                    "model": args.model,
                    "out_dir": str(out),
                },
            )
        except ConfigError as exc:
            raise config_refusal(
                exc, {"trials": "--trials", "seed": "--seed", "workers": "--workers", "model": "--model"}
            ) from None
        check_campaign(cfg)
        print(f"\n== demo campaign: {cond}, {args.trials} trials, seed {args.seed} ==", flush=True)
        rc = run(cfg, out / "report.json")
        if rc != 0:
            return rc
    return rc
