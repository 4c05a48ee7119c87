"""Front-door checks of ``python -m sitl.camera snapshot|grid|publish|serve`` (docs/cli.md): every
argument before a frame is rendered, a port is opened or a file written; each failure is one
:class:`msgs.cli.UsageError` line (status 2)."""

from __future__ import annotations

import argparse

from msgs.cli import UsageError
from msgs.inputs import (
    check_condition,
    check_endpoint,
    check_file,
    check_out_file,
    check_port,
    check_range,
)
from msgs.keys import MAX_INSTANCES, instance_ports

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp")


def _image_out(arg: str, path) -> None:
    check_out_file(arg, path)
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise UsageError(
            arg, str(path), f"an image file ({', '.join(IMAGE_SUFFIXES)})", why="unknown image type"
        )


def _pose(arg: str, pose) -> None:
    n, e, d = pose[:3]
    if not d < 0.0:
        raise UsageError(
            arg, f"<{' '.join(f'{v:g}' for v in pose)}>", "D < 0 m (NED: the camera above the ground)"
        )
    for angle in pose[3:]:
        check_range(arg, angle, -360.0, 360.0, "deg")


def _common(args: argparse.Namespace) -> None:
    for flag, name in (
        ("--camera-config", "camera_config"),
        ("--world-config", "world_config"),
        ("--world", "world"),
    ):
        if getattr(args, name, None) is not None:
            check_file(flag, getattr(args, name), "a YAML config")
    if getattr(args, "seed", None) is not None:
        check_range("--seed", args.seed, 0, 2**31 - 1)
    check_range("--threads", args.threads, 1, 64)
    if getattr(args, "condition", None) is not None:
        check_condition("--condition", args.condition)


def check_args(args: argparse.Namespace) -> None:
    _common(args)
    if args.cmd == "snapshot":
        _pose("--pose", args.pose)
        check_range("--t", args.t, 0.0, None, "s")
        _image_out("--out", args.out)
    elif args.cmd == "grid":
        check_range("--scale", args.scale, 0.05, 4.0)
        _image_out("--out", args.out)
    elif args.cmd == "publish":
        check_range("--instance", args.instance, 0, MAX_INSTANCES - 1)
        check_range("--frames", args.frames, 1, None)
        if args.rate_hz is not None:
            check_range("--rate-hz", args.rate_hz, 0.01, 1000.0, "Hz")
        check_range("--wait-subscriber-s", args.wait_subscriber_s, 0.0, 3600.0, "s")
        _pose("--pose", args.pose)
        check_endpoint("--zenoh-listen", args.zenoh_listen, must_be_free=True)
    elif args.cmd == "serve":
        _check_serve(args)


def _check_serve(args: argparse.Namespace) -> None:
    instance = 0 if args.instance is None else args.instance
    check_range("--instance", instance, 0, MAX_INSTANCES - 1)
    if args.stale_after_s is not None:
        check_range("--stale-after-s", args.stale_after_s, 0.001, 60.0, "s")
    if args.stats_out is not None:
        check_out_file("--stats-out", args.stats_out)
    if args.config is not None:
        check_file("--config", args.config, "a camera-server YAML config")
    if args.pose_from is not None:
        scheme, _, rest = args.pose_from.partition(":")
        host, colon, port_s = rest.rpartition(":")
        if scheme not in ("udpin", "udp", "udpout", "tcp", "tcpin") or not colon or not port_s.isdigit():
            raise UsageError("--pose-from", args.pose_from, "a pymavlink URL like udpin:0.0.0.0:14560")
        if scheme in ("udpin", "udp"):
            check_port("--pose-from", int(port_s), host or "0.0.0.0", "udp")
    port = args.zenoh_port if args.zenoh_port is not None else instance_ports(instance).zenoh_port
    check_port("--zenoh-port", port, "127.0.0.1")  # last: the machine's state
