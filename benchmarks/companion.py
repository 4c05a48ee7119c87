"""Companion benchmark: frame-to-setpoint latency and the frame rate the pipeline keeps up with.

    .venv/bin/python benchmarks/companion.py [--duration-s 30] [--model models/helipad.pt] [--json FILE]

Runs a realtime SITL (camera at 10 Hz) and ``python -m companion --auto-land`` as processes on free
loopback ports, lets the companion fly the landing for ``--duration-s`` of wall time, stops it with
SIGTERM and reads its ``--stats-json``: latency from a frame's arrival (Zenoh callback) to its velocity
setpoint having gone out through MAVSDK, p50/p99; the processed frame rate; and the loop time, whose
inverse is the rate it could sustain. Baseline, measured in the same run after the pair is stopped:
``detector.detect`` alone on every frame of that flight (decoded beforehand), one torch thread.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from companion.camera import decode_payload  # noqa: E402
from msgs import CameraFrame, Keys  # noqa: E402
from msgs.zenoh_session import connect_peer  # noqa: E402

TARGET_P99_MS = 50.0


def free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(cmd: list[str], log: Path) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
    with open(log, "w") as f:
        return subprocess.Popen(
            cmd, cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGTERM)
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()


def wait_for(log: Path, text: str, p: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in log.read_text():
            return
        if p.poll() is not None:
            break
        time.sleep(0.2)
    raise RuntimeError(f"{log.name}: no {text!r}:\n{log.read_text()[-3000:]}")


def run_pair(model: Path, duration_s: float, workdir: Path) -> tuple[dict, list[CameraFrame]]:
    off, gcs, zen = free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_DGRAM), free_port(socket.SOCK_STREAM)
    sitl_log, comp_log, stats = workdir / "sitl.log", workdir / "companion.log", workdir / "stats.json"
    sitl = start([sys.executable, "-m", "sitl", "--clock", "realtime", "--start-ned", "8", "0", "-30",
                  "--offboard-port", str(off), "--gcs-port", str(gcs), "--zenoh-port", str(zen)], sitl_log)  # fmt: skip
    comp = None
    session = None
    frames: list[CameraFrame] = []
    try:
        wait_for(sitl_log, "SITL READY", sitl, 180.0)
        session = connect_peer(f"tcp/127.0.0.1:{zen}")
        session.declare_subscriber(
            Keys.for_instance(0).camera_image,
            lambda s: frames.append(CameraFrame.from_wire(s.payload.to_bytes(), s.attachment.to_bytes())),
        )
        comp = start([sys.executable, "-m", "companion", "--mavlink", f"udpin://127.0.0.1:{off}",
                      "--zenoh-connect", f"tcp/127.0.0.1:{zen}", "--model", str(model), "--auto-land",
                      "--stats-json", str(stats)], comp_log)  # fmt: skip
        wait_for(comp_log, "hold -> acquire", comp, 120.0)
        time.sleep(duration_s)
    finally:
        if comp is not None:
            stop(comp)
        stop(sitl)
        if session is not None:
            session.close()
    return json.loads(stats.read_text()), frames


def detector_baseline(model: Path, frames: list[CameraFrame]) -> float:
    """``detect`` alone on the frames of the same flight (decoded beforehand), one torch thread."""
    import torch

    from companion.perception import load_detector

    torch.set_num_threads(1)
    det = load_detector(model, {"num_threads": 1})
    images = [decode_payload(f.header, f.payload) for f in frames]
    for image in images[:5]:  # warm-up
        det.detect(image)
    times = []
    for image in images:
        t0 = time.perf_counter()
        det.detect(image)
        times.append(time.perf_counter() - t0)
    return float(np.percentile(times, 50) * 1e3)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=30.0, help="wall time of the measured flight")
    ap.add_argument("--model", type=Path, default=ROOT / "models" / "helipad.pt")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench_companion_") as tmp:
        stats, frames = run_pair(args.model, args.duration_s, Path(tmp))
    if not frames or stats.get("frames", 0) == 0:
        print("benchmark failed: no frames reached the companion", file=sys.stderr)
        return 1
    base_ms = detector_baseline(args.model, frames)
    out = {
        "clock": "realtime",
        "camera_rate_hz": 10.0,
        **stats,
        "baseline_detect_only_ms_p50": base_ms,
        "latency_p50_over_detect_only": stats["latency_ms_p50"] / base_ms,
        "target_latency_ms_p99": TARGET_P99_MS,
        "meets_target": stats["latency_ms_p99"] <= TARGET_P99_MS,
        "cpu_count": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
    }
    rows = [
        ("frames acted on", f"{out['frames']}"),
        (
            "frame->setpoint latency p50 / p99",
            f"{out['latency_ms_p50']:.1f} / {out['latency_ms_p99']:.1f} ms",
        ),
        ("  of which detector p50", f"{out.get('detect_ms_p50', float('nan')):.1f} ms"),
        (
            "baseline: detect() alone p50",
            f"{base_ms:.1f} ms (latency p50 = {out['latency_p50_over_detect_only']:.2f}x)",
        ),
        ("processed rate (camera 10 Hz)", f"{out['processed_fps']:.1f} fps, {out['frames_dropped']} dropped"),
        ("sustainable rate (1 / loop p50)", f"{out['sustainable_fps']:.0f} fps"),
        (
            "p99 <= 50 ms",
            f"{out['meets_target']} (load avg {out['load_avg_1min']:.1f} on {out['cpu_count']} cores)",
        ),
    ]
    width = max(len(r[0]) for r in rows)
    print("\n".join(f"{k:<{width}}  {v}" for k, v in rows))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
