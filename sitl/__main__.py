"""``python -m sitl``: the simulator process (vehicle, PX4-like autopilot on MAVLink, camera and sim
control over Zenoh). Prints ``SITL READY`` once MAVLink, Zenoh and the first frame are up."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading

from msgs.config import ConfigError
from msgs.keys import Keys, instance_ports
from msgs.lockstep import ClockMode

log = logging.getLogger("sitl")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m sitl", description=__doc__)
    ap.add_argument("--config", default=None, help="YAML config (default configs/sitl.yaml)")
    ap.add_argument("--instance", type=int, default=None, help="instance N: sysid N+1, ports +N")
    ap.add_argument("--clock", choices=[m.value for m in ClockMode], default=None)
    ap.add_argument("--start-ned", type=float, nargs=3, metavar=("N", "E", "D"), default=None,
                    help="spawn hovering here relative to the pad, armed in Hold (m)")  # fmt: skip
    ap.add_argument("--yaw-deg", type=float, default=None)
    ap.add_argument("--condition", default=None, help="camera condition preset")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument(
        "--offboard-port", type=int, default=None, help="offboard-API peer port (default 14540+N)"
    )
    ap.add_argument("--gcs-port", type=int, default=None, help="ground-station peer port (default 14550+N)")
    ap.add_argument("--zenoh-port", type=int, default=None, help="Zenoh listen port (default 7447+N)")
    ap.add_argument("--no-camera", action="store_true", help="do not render or publish the camera")
    ap.add_argument("--signing-key", default=None, help="MAVLink 2 signing key file for the GCS link")
    ap.add_argument("--set", action="append", default=[], metavar="PARAM=VALUE", help="autopilot parameter")
    ap.add_argument("--stats-out", default=None, help="write loop/link statistics JSON here on exit")
    ap.add_argument("--log-level", default="INFO")
    return ap.parse_args(argv)


def overrides_from(args: argparse.Namespace) -> dict:
    o = {
        "instance": args.instance,
        "clock.mode": args.clock,
        "scenario.start_ned_m": args.start_ned,
        "scenario.yaw_deg": args.yaw_deg,
        "scenario.condition": args.condition,
        "scenario.seed": args.seed,
        "mavlink.offboard_port": args.offboard_port,
        "mavlink.gcs_port": args.gcs_port,
        "mavlink.gcs_signing_key_file": args.signing_key,
        "zenoh.port": args.zenoh_port,
        "scenario.camera": False if args.no_camera else None,
    }
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set {item!r}: expected PARAM=VALUE")
        try:
            o[f"params.{name}"] = float(value)
        except ValueError:
            raise ConfigError(f"--set {item!r}: value is not a number") from None
    return o


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip
    from sitl.app.config import DEFAULT_CONFIG_PATH, load_sitl_config
    from sitl.app.launch import LaunchError, build

    try:
        cfg = load_sitl_config(args.config or DEFAULT_CONFIG_PATH, overrides_from(args))
        ports, keys = instance_ports(cfg.instance), Keys.for_instance(cfg.instance)
        proc, endpoint = build(cfg, ports, keys)
    except (ConfigError, LaunchError) as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # anything else at start-up: the traceback for the log, one line for people
        log.exception("start-up failed")
        print(f"sitl: error: start-up failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    stop = threading.Event()

    def _on_signal(*_) -> None:
        stop.set()
        proc.gate.interrupt()

    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, _on_signal)
    try:
        endpoint.start()
        if proc.camera_on:
            proc._frame(handshake=False)  # the first frame is up before READY
        print("SITL READY", flush=True)
        proc.run(stop)
    finally:
        proc.log_stats()
        if args.stats_out:
            proc.write_stats(args.stats_out)
        endpoint.stop()
        proc.close()
        proc.zenoh.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
