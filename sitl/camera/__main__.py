"""``python -m sitl.camera snapshot|grid|publish|serve``: look at the camera's view, make the README
figure, run a camera-only Zenoh server, or render from an external autopilot's MAVLink pose.

    python -m sitl.camera snapshot --condition night --pose N E D ROLL PITCH YAW --out f.png
    python -m sitl.camera grid --out docs/figures/conditions.jpg
    python -m sitl.camera publish --zenoh-listen tcp/127.0.0.1:7447 --instance 0 --frames 100
    python -m sitl.camera serve --pose-from udpin:0.0.0.0:14550 --condition day --instance 0
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import cv2
import numpy as np

from sitl.camera.config import Condition
from sitl.camera.geometry import euler_to_quat
from sitl.camera.renderer import Camera

GRID_ALTITUDES_M = (20.0, 60.0, 120.0)
GRID_OFFSET_FRACTION = 0.25  # the grid's pad sits off-centre by a quarter of the altitude


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--camera-config", type=Path, default=None, help="camera YAML (default configs/camera.yaml)"
    )
    p.add_argument("--world-config", type=Path, default=None, help="world YAML (default configs/world.yaml)")
    p.add_argument("--seed", type=int, default=0, help="noise and weather seed")
    p.add_argument("--threads", type=int, default=1, help="OpenCV threads")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m sitl.camera", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("snapshot", help="render one frame to an image file")
    _common(s)
    s.add_argument("--condition", default=Condition.DAY.value, help="condition preset (configs/conditions)")
    s.add_argument(
        "--pose",
        type=float,
        nargs=6,
        required=True,
        metavar=("N", "E", "D", "ROLL", "PITCH", "YAW"),
        help="vehicle position NED (m) and attitude (deg)",
    )
    s.add_argument(
        "--vel",
        type=float,
        nargs=3,
        default=(0.0, 0.0, 0.0),
        metavar=("VN", "VE", "VD"),
        help="velocity NED, m/s (motion blur)",
    )
    s.add_argument("--t", type=float, default=0.0, help="sim time, s")
    s.add_argument("--box", action="store_true", help="draw the true pad box")
    s.add_argument("--out", type=Path, required=True)
    g = sub.add_parser("grid", help="all conditions at 20, 60 and 120 m (the README figure)")
    _common(g)
    g.add_argument("--out", type=Path, required=True)
    g.add_argument("--scale", type=float, default=0.5, help="tile scale in the figure")
    pb = sub.add_parser("publish", help="render and publish frames over Zenoh (camera-only server)")
    _common(pb)
    pb.add_argument("--condition", default=Condition.DAY.value)
    pb.add_argument("--zenoh-listen", required=True, help="endpoint to listen on, e.g. tcp/127.0.0.1:7447")
    pb.add_argument(
        "--instance", type=int, default=0, help="vehicle instance N: key vtol/{N+1}/camera/down/image"
    )
    pb.add_argument("--frames", type=int, default=100)
    pb.add_argument("--rate-hz", type=float, default=None, help="default: the camera's rate")
    pb.add_argument("--pose", type=float, nargs=6, default=(5.0, -3.0, -40.0, 0.0, 0.0, 0.0))
    pb.add_argument("--descent-m-s", type=float, default=0.0)
    pb.add_argument("--wall-stamps", action="store_true", help="stamp_us = wall clock (latency measurement)")
    pb.add_argument("--wait-subscriber-s", type=float, default=10.0, help="wait this long for a subscriber")
    _serve_parser(sub)
    return ap


def _serve_parser(sub) -> None:
    sv = sub.add_parser(
        "serve", help="render from an external autopilot's MAVLink pose (hardware in the loop)"
    )
    sv.add_argument(
        "--config", type=Path, default=None, help="server YAML (default configs/camera_serve.yaml)"
    )
    sv.add_argument("--pose-from", default=None, help="pymavlink URL (default udpin:0.0.0.0:14550)")
    sv.add_argument("--condition", default=None)
    sv.add_argument("--seed", type=int, default=None, help="noise and weather seed")
    sv.add_argument("--instance", type=int, default=None, help="instance N: keys vtol/{N+1}, Zenoh 7447+N")
    sv.add_argument("--world", default=None, help="world YAML (default configs/world.yaml)")
    sv.add_argument("--camera-config", default=None, help="camera YAML (default configs/camera.yaml)")
    sv.add_argument("--zenoh-port", type=int, default=None, help="Zenoh listen port (default 7447+N)")
    sv.add_argument("--sysid", type=int, default=None, help="autopilot system id (default: the first seen)")
    sv.add_argument("--pad-offset-ned", type=float, nargs=3, default=None, metavar=("N", "E", "D"),
                    help="the pad in the autopilot's local NED frame, m")  # fmt: skip
    sv.add_argument("--stale-after-s", type=float, default=None, help="pose age that stops frames, s")
    sv.add_argument("--stats-out", type=Path, default=None, help="write counters and latency JSON on exit")
    sv.add_argument("--threads", type=int, default=1, help="OpenCV threads")


def _camera(args, condition: str) -> Camera:
    cv2.setNumThreads(args.threads)
    return Camera.from_config(args.camera_config, args.world_config, condition=condition, seed=args.seed)


def snapshot(args) -> int:
    cam = _camera(args, args.condition)
    n, e, d, roll, pitch, yaw = args.pose
    q = euler_to_quat(*np.deg2rad([roll, pitch, yaw]))
    frame = cam.render([n, e, d], q, args.vel, [0.0, 0.0, 0.0], args.t)
    img = frame.image_bgr.copy()
    if args.box and frame.pad_box_px is not None:
        x0, y0, x1, y1 = (int(round(v)) for v in frame.pad_box_px)
        cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), (0, 0, 255), 1)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), img):
        print(f"could not write {args.out}", file=sys.stderr)
        return 1
    print(
        f"{args.out}: {args.condition}, pad box {frame.pad_box_px}, exposure {frame.exposure_s * 1e3:.2f} ms, "
        f"gain {frame.gain:.1f}"
    )
    return 0


def grid_image(cam: Camera, scale: float) -> np.ndarray:
    """Rows: conditions; columns: 20, 60, 120 m above ground, pad off-centre, slight attitude."""
    rows = []
    q = euler_to_quat(*np.deg2rad([2.0, -3.0, 20.0]))
    for cond in Condition:
        cam.set_condition(cond, 0)
        tiles = []
        for alt in GRID_ALTITUDES_M:
            off = GRID_OFFSET_FRACTION * alt
            img = cam.render([off, -0.6 * off, -alt], q, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 1.0).image_bgr
            img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            cv2.putText(
                img,
                f"{cond.value} {alt:.0f} m",
                (6, 18),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                (255, 255, 255),
                1,
                cv2.LINE_AA,
            )
            tiles.append(img)
        rows.append(np.hstack(tiles))
    return np.vstack(rows)


def grid(args) -> int:
    cam = _camera(args, Condition.DAY.value)
    img = grid_image(cam, args.scale)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), img, [cv2.IMWRITE_JPEG_QUALITY, 85])
    print(f"{args.out}: {img.shape[1]}x{img.shape[0]}")
    return 0


def publish_cmd(args) -> int:
    from msgs.zenoh_session import open_peer
    from sitl.camera.publish import PublishPlan, key_for_instance, publish

    cam = _camera(args, args.condition)
    n, e, d, roll, pitch, yaw = args.pose
    plan = PublishPlan(
        key_for_instance(args.instance),
        args.frames,
        args.rate_hz or cam.rate_hz,
        (n, e, d),
        (roll, pitch, yaw),
        args.descent_m_s,
        args.wall_stamps,
        args.wait_subscriber_s,
    )
    with open_peer(listen=[args.zenoh_listen]) as session:
        print("CAMERA READY", flush=True)
        sent = publish(cam, session, plan)
    print(f"published {sent} frames on {plan.key}", flush=True)
    return 0


def serve_cmd(args) -> int:
    import signal
    import threading

    from msgs.config import ConfigError
    from sitl.camera.serve import CameraServer, load_serve_config

    logging.getLogger().setLevel(logging.INFO)
    overrides = {
        "pose_from": args.pose_from, "condition": args.condition, "seed": args.seed, "instance": args.instance,
        "world_config": args.world, "camera_config": args.camera_config, "zenoh_port": args.zenoh_port,
        "sysid": args.sysid, "stale_after_s": args.stale_after_s,
        "pad_offset_ned_m": None if args.pad_offset_ned is None else tuple(args.pad_offset_ned),
    }  # fmt: skip
    cv2.setNumThreads(args.threads)
    try:
        server = CameraServer(load_serve_config(args.config, overrides))
    except (ConfigError, ValueError, FileNotFoundError, OSError) as exc:
        print(f"camera serve: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    print("CAMERA READY", flush=True)
    try:
        server.run(stop)
    finally:
        if args.stats_out:
            server.write_stats(args.stats_out)
        logging.getLogger(__name__).info("camera server stats: %s", server.stats())
        server.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    """Exit status (docs/cli.md): 0 done, 1 an output could not be written, 2 input refused."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    args = _parser().parse_args(argv)
    from sitl.camera.cli_checks import check_args

    check_args(args)  # before rendering, opening a port or writing (UsageError: msgs.cli.guard, status 2)
    cmds = {"snapshot": snapshot, "grid": grid, "publish": publish_cmd, "serve": serve_cmd}
    return cmds[args.cmd](args)


if __name__ == "__main__":
    from msgs.cli import guard

    sys.exit(guard("python -m sitl.camera", main))
