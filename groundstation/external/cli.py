"""``python -m groundstation launch --external-autopilot --mavlink URL ...`` (also
``python -m groundstation.external``): one landing against an external autopilot; report JSON.

    python -m groundstation launch --external-autopilot --mavlink udpin:0.0.0.0:14550 \\
        --start-ned 10 0 -30 --model models/helipad.pt --condition day --out out/external
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
from pathlib import Path

from groundstation.external.config import load_external_config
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
    }  # fmt: skip
    try:
        cfg = load_external_config(args.config, overrides)
    except ConfigError as exc:
        print(f"external: {exc}", file=sys.stderr)
        return 2
    if not Path(cfg.model).exists():
        print(f"external: model not found: {cfg.model}", file=sys.stderr)
        return 2
    from groundstation.external.run import run_external

    out = Path(args.out)
    stop = threading.Event()
    signal.signal(signal.SIGTERM, _interrupt)  # stop the children on the way out, as on Ctrl-C
    try:
        rep = run_external(cfg, out, stop)
    except (ChildError, GcsError, OSError) as exc:
        print(f"external: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        stop.set()
        print("external: interrupted", file=sys.stderr)
        return 130
    report = Path(args.report) if args.report else out / "external.json"
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(json.dumps(rep, indent=2))
    err = (
        "-"
        if rep["final_error_xy_m"] is None
        else f"{rep['final_error_xy_m']:.2f} m xy, {rep['final_error_z_m']:+.2f} m z"
    )
    print(f"{rep['outcome']}: success={rep['success']} error {err}; report: {report}")
    if len(rep["trials"]) > 1:
        print(f"{len(rep['trials'])} trials: success rate {rep['success_rate']:.2f}, 95% CI {rep['ci95']}")
    return 0 if rep["success_rate"] == 1.0 else 3
