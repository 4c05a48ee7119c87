"""``python -m groundstation launch --external-autopilot --mavlink URL ...`` (also
``python -m groundstation.external``): one landing against an external autopilot; report JSON.

    python -m groundstation launch --external-autopilot --mavlink udpin:0.0.0.0:14550 \\
        --start-ned 10 0 -30 --model models/helipad.pt --condition day --out out/external [--trials 10]

``--trials N --start-box S`` draws each start as a SITL campaign does (uniform in configs/campaign.yaml's
start box, its ranges scaled by S for a small vehicle). The report (campaign schema) is rewritten after
every trial; Ctrl-C or SIGTERM leaves it with every trial flown (exit 130).
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path

from groundstation.campaign.config import load_campaign_config
from groundstation.external.config import load_external_config, scaled_start_box
from groundstation.external.gcs import GcsError
from groundstation.procs import ChildError
from msgs.config import ConfigError


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m groundstation launch --external-autopilot", description=__doc__
    )
    ap.add_argument("--external-autopilot", action="store_true", help="(the launch flag that selects this)")
    ap.add_argument("--config", help="YAML (default configs/external.yaml)")
    ap.add_argument(
        "--mavlink", help="GCS link to the autopilot, pymavlink URL (default udpin:0.0.0.0:14550+N)"
    )
    ap.add_argument(
        "--companion-mavlink", help="the companion's MAVSDK URL (default udpin://0.0.0.0:14540+N)"
    )
    ap.add_argument("--instance", type=int)
    ap.add_argument("--pose-port", type=int, help="camera server pose port (default 14560+N)")
    ap.add_argument("--zenoh-port", type=int, help="camera server Zenoh port (default 7447+N)")
    ap.add_argument(
        "--start-ned", nargs=3, type=float, metavar=("N", "E", "D"), help="start relative to the pad, m"
    )
    ap.add_argument("--yaw-deg", type=float)
    ap.add_argument("--trials", type=int, help="landings in a row (default 1)")
    ap.add_argument(
        "--start-box", type=float, metavar="SCALE",
        help="draw starts in configs/campaign.yaml's start box scaled by SCALE (0.25: +-10 m, 5-30 m up)",
    )  # fmt: skip
    ap.add_argument(
        "--ready-timeout-s", type=float, help="wait for readiness and retries per trial, s (default 60)"
    )
    ap.add_argument(
        "--max-failures", type=int, help="stop after this many failed trials in a row (default 3)"
    )
    ap.add_argument(
        "--pad-offset-ned", nargs=3, type=float, metavar=("N", "E", "D"), help="pad in local NED, m"
    )
    ap.add_argument("--condition")
    ap.add_argument("--seed", type=int)
    ap.add_argument("--model")
    ap.add_argument("--companion-config")
    ap.add_argument("--rest-height-m", type=float, help="local z of the landed vehicle above the pad, m")
    ap.add_argument("--out", default="out/external")
    ap.add_argument("--report", help="report JSON (default OUT/external.json)")
    ap.add_argument("-v", "--verbose", action="store_true")
    return ap


def _interrupt(*_args) -> None:
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip
    tup = lambda v: None if v is None else tuple(v)  # noqa: E731
    overrides = {
        "mavlink_url": args.mavlink, "companion_mavlink_url": args.companion_mavlink, "instance": args.instance,
        "pose_port": args.pose_port, "zenoh_port": args.zenoh_port, "start_ned_m": tup(args.start_ned),
        "yaw_deg": args.yaw_deg, "pad_offset_ned_m": tup(args.pad_offset_ned), "condition": args.condition,
        "seed": args.seed, "model": args.model, "companion_config": args.companion_config,
        "scoring.rest_height_m": args.rest_height_m, "trials": args.trials,
        "readiness.timeout_s": args.ready_timeout_s, "max_consecutive_failures": args.max_failures,
    }  # fmt: skip
    try:
        if args.start_box is not None:
            if args.start_ned is not None:
                raise ConfigError("give --start-ned (one start) or --start-box (drawn starts), not both")
            overrides["starts"] = scaled_start_box(load_campaign_config().start, args.start_box).model_dump()
        cfg = load_external_config(args.config, overrides)
    except ConfigError as exc:
        print(f"external: {exc}", file=sys.stderr)
        return 2
    if not Path(cfg.model).exists():
        print(f"external: model not found: {cfg.model}", file=sys.stderr)
        return 2
    from groundstation.external.run import run_external

    out = Path(args.out)
    report = Path(args.report) if args.report else out / "external.json"
    stop = threading.Event()
    signal.signal(signal.SIGTERM, _interrupt)  # stop the children on the way out, as on Ctrl-C
    try:
        rep = run_external(cfg, out, stop, report)
    except (ChildError, GcsError, OSError) as exc:
        print(f"external: {exc}; report: {report}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        stop.set()
        print(f"external: interrupted; report of the trials flown: {report}", file=sys.stderr)
        return 130
    _summary(rep, report)
    return 0 if rep["trials_done"] and rep["success_rate"] == 1.0 else 3


def _summary(rep: dict, report: Path) -> None:
    for t in rep["trials"]:
        err = (
            "-"
            if t["final_error_xy_m"] is None
            else f"{t['final_error_xy_m']:.2f} m xy, {t['final_error_z_m']:+.2f} m z"
        )
        why = f" ({t['reason']})" if t["reason"] else ""
        print(f"trial {t['index']}: {t['outcome']} success={t['success']} error {err}{why}")
    lo, hi = rep["ci95"]
    print(f"{rep['successes']}/{rep['trials_done']} landed (95% CI {lo:.2f}-{hi:.2f}); report: {report}")
    if rep["external"]["stop_reason"]:
        print(f"stopped early: {rep['external']['stop_reason']}")
