"""``python -m companion``: the companion-computer process (see README "On the aircraft").

    python -m companion [--config configs/companion.yaml] [--instance N] [--mavlink URL]
        [--zenoh-connect tcp/127.0.0.1:P] [--camera zenoh|opencv:SRC] [--model CKPT] [--auto-land]
        [--stats-json FILE] [--log-level INFO]

Flags override config fields; SIGTERM/SIGINT stop it cleanly (the stats file is written on the way out).
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import signal
import sys
from pathlib import Path

from companion.config import DEFAULT_CONFIG_PATH, load_companion_config
from msgs.cli import ExitCode, UsageError, config_refusal, flags_given, guard, one_line
from msgs.config import ConfigError
from msgs.inputs import check_endpoint, check_file, check_mavsdk_url, check_model, check_out_file
from msgs.profiling import name_os_thread

log = logging.getLogger("companion")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m companion", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG_PATH, help="companion YAML config")
    p.add_argument("--instance", type=int, help="vehicle instance N: ports 14540+N, 7447+N, keys vtol/{N+1}")
    p.add_argument("--mavlink", help="MAVSDK URL, e.g. udpin://0.0.0.0:14540 or serial:///dev/ttyACM0:921600")
    p.add_argument("--zenoh-connect", help="Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447")
    p.add_argument("--camera", help="'zenoh' or 'opencv:<device index | file | URL>'")
    p.add_argument("--model", help="detector checkpoint (.pt) or ensemble directory")
    p.add_argument(
        "--auto-land", action="store_true", default=None, help="land without waiting for a command"
    )
    p.add_argument("--stats-json", type=Path, help="write latency/frame statistics here on exit")
    p.add_argument("--log-level", default="INFO", help="logging level (DEBUG, INFO, WARNING)")
    return p.parse_args(argv)


async def _run(runtime) -> None:
    task = asyncio.current_task()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, task.cancel)
    try:
        await runtime.run()
    except asyncio.CancelledError:
        log.info("companion: stopped")


def main(argv: list[str] | None = None) -> int:
    name_os_thread("comp-loop")
    args = parse_args(argv)
    if args.log_level.upper() not in logging.getLevelNamesMapping():
        raise UsageError("--log-level", args.log_level, "DEBUG, INFO, WARNING, ERROR")
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    overrides = {
        "link.instance": args.instance,
        "link.mavlink_url": args.mavlink,
        "link.zenoh_connect": args.zenoh_connect,
        "camera.source": args.camera,
        "detector.model_path": args.model,
        "mission.auto_land": args.auto_land,
    }
    check_file("--config", args.config, "a companion YAML config")
    try:
        cfg = load_companion_config(args.config, overrides)
    except ConfigError as exc:
        raise config_refusal(exc, flags_given(overrides, FLAGS)) from None
    check_inputs(cfg, args)
    from companion.app import Runtime  # after the checks: these imports pull in torch and MAVSDK
    from companion.perception import load_detector

    try:
        d = cfg.detector
        detector = load_detector(
            d.model_path, {"num_threads": d.num_threads, "conf_threshold": d.min_confidence}, d.runtime
        )
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(
            "--model", str(cfg.detector.model_path), "a loadable detector", why=one_line(exc)
        ) from None
    from mavsdk.asyncio import MavsdkError

    try:
        asyncio.run(_run(Runtime(cfg, detector, args.stats_json)))
    except (OSError, MavsdkError) as exc:  # the link or the camera failed: infrastructure, not input
        print(f"python -m companion: error: {type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
        return ExitCode.INFRA
    return ExitCode.OK


FLAGS = {
    "link.instance": "--instance", "link.mavlink_url": "--mavlink", "link.zenoh_connect": "--zenoh-connect",
    "camera.source": "--camera", "detector.model_path": "--model",
}  # fmt: skip


def check_inputs(cfg, args: argparse.Namespace) -> None:
    """The model loads, the links and the camera source are well formed, the stats file can be written."""
    if cfg.link.mavlink_url:
        check_mavsdk_url("--mavlink" if args.mavlink else "link.mavlink_url", cfg.link.mavlink_url)
    if cfg.link.zenoh_connect:
        check_endpoint(
            "--zenoh-connect" if args.zenoh_connect else "link.zenoh_connect", cfg.link.zenoh_connect
        )
    src = cfg.camera.source.removeprefix("opencv:")
    is_file = cfg.camera.source.startswith("opencv:") and not src.isdigit() and "://" not in src
    if is_file and not src.startswith("/dev/"):
        check_file(
            "--camera", src, "'zenoh', or opencv: with a device index, an existing video file or a URL"
        )
    if args.stats_json:
        check_out_file("--stats-json", args.stats_json)
    check_model("--model" if args.model else "detector.model_path", cfg.detector.model_path)


if __name__ == "__main__":
    sys.exit(guard("python -m companion", main))
