"""Camera benchmark: render + JPEG encode frames per second per condition, and Zenoh latency across processes.

    .venv/bin/python benchmarks/camera.py [--frames 60] [--json FILE] [--pose-latency-only]

One core: OpenCV runs single-threaded. Frames follow a descent from 120 m to 5 m with drift, attitude
and body rates (so level changes and motion blur are exercised). Both wall-clock and CPU-time rates are
reported (the CPU rate is what one free core gives when other work shares the machine). The named
baseline, measured in the same run, is the bare geometry: the same warp of the same level plus the
JPEG encode, without lighting, weather or sensor effects; ``vs_baseline`` is the full pipeline's cost
over it. Latency: a publisher process stamps each frame with the wall clock just before ``put``; this
process subscribes and takes the difference on arrival (same machine, same clock).
Pose-to-frame latency (``pose_to_frame_latency``): this process plays a MAVLink autopilot (30 Hz
LOCAL_POSITION_NED + ATTITUDE_QUATERNION on UDP) for ``python -m sitl.camera serve`` and times each frame
from the send of the pose that made it due to its arrival over Zenoh (render + encode + both links);
the server's own receive-to-published figure comes from its stats file.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from sitl.camera import Camera, Condition, euler_to_quat, load_camera_config  # noqa: E402
from sitl.world import get_world, load_world_config  # noqa: E402

TARGETS_FPS = {"day": 100.0, "night_rain": 50.0}
RESOLUTIONS = ((448, 448), (640, 480))


def trajectory(n: int) -> list[tuple]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        a = i / max(n - 1, 1)
        alt = 120.0 * (1 - a) + 5.0 * a
        pos = [30.0 * (1 - a), 25.0 * (1 - a), -alt]
        q = euler_to_quat(*np.deg2rad(rng.normal(0.0, 4.0, 3)) + [0.0, 0.0, 0.4])
        out.append((pos, q, [-0.8, -0.7, 1.0], rng.normal(0.0, 0.15, 3), 0.1 * i))
    return out


def _time(fn, frames) -> tuple[float, float]:
    w0, c0 = time.perf_counter(), time.process_time()
    for f in frames:
        fn(f)
    return time.perf_counter() - w0, time.process_time() - c0


def bench_render(cam: Camera, frames: list[tuple]) -> dict:
    def full(f):
        cam.encode(cam.render(*f), 0, 0)

    st = cam._state  # the baseline warps the very same lit level as the full pipeline

    def bare(f):
        img = cam._warp(st, cam.pose(f[0], f[1]))
        cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, cam.cfg.jpeg_quality])

    for f in frames[:5]:
        full(f)
    wall, cpu = _time(full, frames)
    b_wall, b_cpu = _time(bare, frames)
    n = len(frames)
    return {
        "fps_wall": n / wall,
        "fps_cpu": n / cpu,
        "baseline_fps_cpu": n / b_cpu,
        "vs_baseline": cpu / b_cpu,
        "ms_per_frame_cpu": 1e3 * cpu / n,
    }


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_latency(frames: int, rate_hz: float) -> dict:
    from msgs.camera import CameraFrame
    from msgs.keys import Keys
    from msgs.zenoh_session import connect_peer

    port = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        world = Path(tmp) / "world.yaml"
        world.write_text(
            "surroundings: false\ntexture: {base_texel_m: 0.05, level_size_px: 1024, levels: 4}\n"
        )
        cmd = [
            sys.executable,
            "-m",
            "sitl.camera",
            "publish",
            "--zenoh-listen",
            f"tcp/127.0.0.1:{port}",
            "--world-config",
            str(world),
            "--frames",
            str(frames),
            "--rate-hz",
            str(rate_hz),
            "--wall-stamps",
            "--instance",
            "5",
            "--descent-m-s",
            "1.0",
        ]
        pub = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lat_ms: list[float] = []
        done = threading.Event()

        def on_sample(s):
            now = time.time_ns() // 1000
            fr = CameraFrame.from_wire(s.payload.to_bytes(), s.attachment.to_bytes())
            lat_ms.append((now - fr.header.stamp_us) / 1e3)
            if len(lat_ms) >= frames:
                done.set()

        try:
            with connect_peer(f"tcp/127.0.0.1:{port}") as session:
                sub = session.declare_subscriber(Keys.for_instance(5).camera_image, on_sample)
                done.wait(timeout=60 + frames / rate_hz)
                sub.undeclare()
        finally:
            try:
                pub.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pub.kill()
                pub.wait()
    a = np.array(lat_ms)
    return {
        "frames": int(a.size),
        "p50_ms": float(np.percentile(a, 50)) if a.size else None,
        "p99_ms": float(np.percentile(a, 99)) if a.size else None,
    }


def bench_pose_latency(frames: int, pose_rate_hz: float = 30.0) -> dict:
    """MAVLink pose sent -> frame received, p50/p99 (ms), against the camera server as a real process."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    from msgs.camera import CameraFrame
    from msgs.keys import Keys
    from msgs.zenoh_session import connect_peer

    zport = _free_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u:
        u.bind(("127.0.0.1", 0))
        mport = u.getsockname()[1]
    tmp = tempfile.TemporaryDirectory()
    stats_path = Path(tmp.name) / "serve.json"
    cmd = [sys.executable, "-m", "sitl.camera", "serve", "--pose-from", f"udpin:127.0.0.1:{mport}",
           "--zenoh-port", str(zport), "--instance", "5", "--stats-out", str(stats_path)]  # fmt: skip
    srv = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    sent_wall: dict[int, float] = {}
    got: list[tuple[int, float]] = []
    try:
        while srv.stdout.readline().strip() != "CAMERA READY":
            if srv.poll() is not None:
                raise RuntimeError("camera server did not start")
        with connect_peer(f"tcp/127.0.0.1:{zport}") as session:

            def on_sample(s):
                fr = CameraFrame.from_wire(s.payload.to_bytes(), s.attachment.to_bytes())
                got.append((fr.header.stamp_us, time.perf_counter()))

            sub = session.declare_subscriber(Keys.for_instance(5).camera_image, on_sample)
            time.sleep(1.0)
            ap = mavutil.mavlink_connection(f"udpout:127.0.0.1:{mport}", source_system=1, dialect="common")
            n_poses = int(frames * pose_rate_hz / 10.0) + 10
            for i, (pos, q, vel, omega, _) in enumerate(trajectory(n_poses)):
                ms = 1000 + int(round(i * 1000.0 / pose_rate_hz))
                sent_wall[ms] = time.perf_counter()
                ap.mav.local_position_ned_send(ms, *map(float, pos), *map(float, vel))
                ap.mav.attitude_quaternion_send(ms, *map(float, q), *map(float, omega))
                if i % 30 == 0:
                    ap.mav.heartbeat_send(2, 12, 129, 4 << 16 | 3 << 24, 4)
                time.sleep(max(0.0, sent_wall[ms] + 1.0 / pose_rate_hz - time.perf_counter()))
            time.sleep(0.5)
            sub.undeclare()
            ap.close()
    finally:
        srv.terminate()
        srv.wait(timeout=10)
    server = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    tmp.cleanup()
    stamps_ms = np.array(sorted(sent_wall))
    lat = []
    for stamp_us, t_recv in got:  # the frame at t_k became due with the first pose at or after t_k
        i = int(np.searchsorted(stamps_ms, stamp_us / 1000.0 - 1e-6))
        if i < stamps_ms.size:
            lat.append((t_recv - sent_wall[int(stamps_ms[i])]) * 1e3)
    a = np.array(lat)
    return {
        "frames": int(a.size),
        "pose_rate_hz": pose_rate_hz,
        "p50_ms": float(np.percentile(a, 50)) if a.size else None,
        "p99_ms": float(np.percentile(a, 99)) if a.size else None,
        "server_receive_to_published_ms": server.get("pose_to_frame_ms"),
    }


def _print_pose_latency(r: dict) -> None:
    srv = r["server_receive_to_published_ms"] or {}
    print(
        f"pose->frame latency over {r['frames']} frames (MAVLink send -> Zenoh receive): p50 {r['p50_ms']:.1f} ms, "
        f"p99 {r['p99_ms']:.1f} ms; inside the server (receive -> published): p50 {srv.get('p50', float('nan')):.1f} ms, "
        f"p99 {srv.get('p99', float('nan')):.1f} ms"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--latency-frames", type=int, default=200)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--pose-frames", type=int, default=100, help="frames of the pose-to-frame latency run")
    ap.add_argument("--pose-latency-only", action="store_true", help="only the camera server's latency")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    if args.pose_latency_only:
        r = bench_pose_latency(args.pose_frames)
        _print_pose_latency(r)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            load = os.getloadavg()[0]
            args.json.write_text(
                json.dumps({"pose_to_frame_latency": r, "load_average_1min": load}, indent=2)
            )
        return 0
    world = get_world(load_world_config())
    frames = trajectory(args.frames)
    results: dict = {"render": {}, "targets_fps": TARGETS_FPS}
    print(
        f"{'size':>8} {'condition':>11} {'fps cpu':>8} {'fps wall':>8} {'ms/frame':>8} {'baseline':>8} {'x base':>6}"
    )
    for w, h in RESOLUTIONS:
        cfg = load_camera_config(overrides={"width_px": w, "height_px": h})
        cam = Camera(cfg, world, Condition.DAY, 0)
        for cond in Condition:
            cam.set_condition(cond, 0)
            r = bench_render(cam, frames)
            results["render"][f"{w}x{h}/{cond.value}"] = r
            print(
                f"{w}x{h:<4} {cond.value:>11} {r['fps_cpu']:8.1f} {r['fps_wall']:8.1f} {r['ms_per_frame_cpu']:8.2f} "
                f"{r['baseline_fps_cpu']:8.1f} {r['vs_baseline']:6.2f}"
            )
    results["zenoh_latency"] = lat = bench_latency(args.latency_frames, 20.0)
    print(
        f"zenoh publish->receive latency over {lat['frames']} frames: p50 {lat['p50_ms']:.2f} ms, "
        f"p99 {lat['p99_ms']:.2f} ms"
    )
    results["pose_to_frame_latency"] = bench_pose_latency(args.pose_frames)
    _print_pose_latency(results["pose_to_frame_latency"])
    ok = all(results["render"][f"448x448/{c}"]["fps_cpu"] >= t for c, t in TARGETS_FPS.items())
    results["targets_met"] = ok
    results["load_average_1min"] = os.getloadavg()[0]  # the wall rates are only meaningful on an idle machine
    print(
        "targets (448x448, cpu time):",
        "met" if ok else "NOT met",
        TARGETS_FPS,
        f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)",
    )
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
