"""``python -m sitl``: the simulator process (vehicle, PX4-like autopilot on MAVLink, camera and sim
control over Zenoh). Prints ``SITL READY`` once MAVLink, Zenoh and the first frame are up."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
import time

from msgs.cli import ExitCode, UsageError, closest, config_refusal, flags_given, guard, listing, one_line
from msgs.config import ConfigError
from msgs.inputs import (
    check_condition,
    check_file,
    check_out_file,
    check_override_keys,
    check_port,
    check_start_ned,
    config_keys,
)
from msgs.keys import Keys, instance_ports
from msgs.lockstep import ClockMode
from msgs.profiling import name_os_thread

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
    o.update(set_overrides(args.set))
    return o


def set_overrides(items: list[str]) -> dict:
    """``--set``: ``PARAM=V`` sets an autopilot parameter (PX4 name); ``a.b=V`` (dotted) any config field.

    Refuses unknown names with the nearest valid ones, and values outside a parameter's range."""
    import yaml

    from sitl.app.config import SitlConfig
    from sitl.autopilot.params import SPECS, ParamError, ParamStore

    o: dict = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(
                "--set", item, "PARAM=VALUE (an autopilot parameter) or a.b=VALUE (a config field)"
            )
        if "." in name:
            check_override_keys(SitlConfig, [name])
            o[name] = yaml.safe_load(value)
            continue
        spec = SPECS.get(name)
        if spec is None:
            near = closest(name, [*SPECS, *config_keys(SitlConfig)])
            raise UsageError("--set", name, f"an autopilot parameter or a dotted config field; nearest: {listing(near)}",
                             why="unknown parameter")  # fmt: skip
        try:
            number = float(value)
        except ValueError:
            raise UsageError(
                f"--set {name}", value, f"a number in [{spec.lo:g}, {spec.hi:g}] {spec.unit}"
            ) from None
        try:
            ParamStore({name: number})
        except ParamError:
            allowed = f"{spec.lo:g} to {spec.hi:g} {spec.unit}".strip()
            allowed += f", one of {list(spec.allowed)}" if spec.allowed is not None else ""
            raise UsageError(f"--set {name}", number, allowed) from None
        o[f"params.{name}"] = number
    return o


SITL_FLAGS = {
    "instance": "--instance", "clock.mode": "--clock", "scenario.start_ned_m": "--start-ned",
    "scenario.yaw_deg": "--yaw-deg", "scenario.condition": "--condition", "scenario.seed": "--seed",
    "mavlink.offboard_port": "--offboard-port", "mavlink.gcs_port": "--gcs-port", "zenoh.port": "--zenoh-port",
    "mavlink.gcs_signing_key_file": "--signing-key",
}  # fmt: skip


def check_inputs(cfg, args: argparse.Namespace, ports) -> None:
    """Everything the SITL is given, before it opens a port or starts its renderer (UsageError)."""
    from sitl.world.config import load_world_config

    s = cfg.scenario
    check_condition("--condition", s.condition)
    for flag, path in (("--set vehicle_config", cfg.vehicle_config), ("--set camera_config", cfg.camera_config),
                       ("--set world_config", cfg.world_config), ("--signing-key", cfg.mavlink.gcs_signing_key_file)):  # fmt: skip
        if path is not None:
            check_file(flag, path)
    if s.start_ned_m is not None:
        check_start_ned("--start-ned", s.start_ned_m, load_world_config(cfg.world_config).extent_m)
    if args.stats_out:
        check_out_file("--stats-out", args.stats_out)
    check_port(
        "--zenoh-port", cfg.zenoh.port or ports.zenoh_port, cfg.zenoh.listen_host
    )  # last: the machine's state
    for flag, port in (("mavlink.local_offboard_port", cfg.mavlink.local_offboard_port),
                       ("mavlink.local_gcs_port", cfg.mavlink.local_gcs_port)):  # fmt: skip
        if port:
            check_port(flag, port, cfg.mavlink.bind_host, "udp")


def main(argv: list[str] | None = None) -> int:
    name_os_thread("sitl-loop")
    """Exit status (docs/cli.md): 0 stopped cleanly, 2 input refused (nothing opened), 3 start-up failed."""
    args = parse_args(argv)
    if args.log_level.upper() not in logging.getLevelNamesMapping():
        raise UsageError("--log-level", args.log_level, "DEBUG, INFO, WARNING, ERROR")
    logging.basicConfig(level=args.log_level.upper(), stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip
    from sitl.app.config import DEFAULT_CONFIG_PATH, load_sitl_config
    from sitl.app.launch import LaunchError, build

    if args.config is not None:
        check_file("--config", args.config, "a SITL YAML config")
    over = overrides_from(args)
    try:
        cfg = load_sitl_config(args.config or DEFAULT_CONFIG_PATH, over)
    except ConfigError as exc:
        set_keys = set(set_overrides(args.set))
        flags = flags_given({k: v for k, v in over.items() if k not in set_keys}, SITL_FLAGS, set_keys)
        raise config_refusal(exc, flags) from None
    ports, keys = instance_ports(cfg.instance), Keys.for_instance(cfg.instance)
    check_inputs(cfg, args, ports)
    try:
        proc, endpoint = build(cfg, ports, keys)
    except (ConfigError, LaunchError) as exc:
        print(f"sitl: error: {one_line(exc)}", file=sys.stderr)
        return ExitCode.INFRA
    except Exception as exc:  # anything else at start-up: the traceback for the log, one line for people
        log.exception("start-up failed")
        print(f"sitl: error: start-up failed: {type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
        return ExitCode.INFRA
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
        proc.startup_cpu_s = time.process_time()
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
    sys.exit(guard("python -m sitl", main))
