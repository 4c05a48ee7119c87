"""SITL benchmark: realtime loop jitter, lockstep speed, MAVLink message rates (measured vs configured).

    .venv/bin/python benchmarks/sitl.py [--json FILE] [--duration-s 20]

1. Realtime, telemetry on, a ground station counting what arrives: the 200 Hz tick period p50/p99
   (from the process's own loop statistics), without the camera (baseline) and with it.
2. The measured rate of each MAVLink stream against its configured rate.
3. Lockstep sim seconds per wall second: no camera (free-running physics, the ceiling) and with the
   camera and a scripted companion that acknowledges every frame (the real handshake).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

# This file is named like the package it measures: drop its own folder from the path so that
# ``import sitl`` finds the package, not this script.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository, for tests.sitl_harness

from msgs import CameraFrame, FrameAck  # noqa: E402
from sitl.app.config import load_sitl_config  # noqa: E402
from sitl.mavlink import client as mc  # noqa: E402
from tests.sitl_harness import SimLink, SitlProcessHandle  # noqa: E402


def realtime_run(duration_s: float, camera: bool) -> dict:
    stats_path = Path(tempfile.mkstemp(suffix=".json")[1])
    args = ["--start-ned", "0", "0", "-30", "--stats-out", str(stats_path)] + (
        [] if camera else ["--no-camera"]
    )
    counts: Counter[str] = Counter()
    with SitlProcessHandle(*args) as h:
        conn = mc.connect(h.ports.offboard)
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:  # settle
            conn.recv_match(blocking=True, timeout=0.1)
        t0 = time.monotonic()
        while time.monotonic() - t0 < duration_s:
            m = conn.recv_match(blocking=True, timeout=0.1)
            if m is not None:
                counts[m.get_type()] += 1
        window_s = time.monotonic() - t0
        conn.close()
    s = json.loads(stats_path.read_text())
    return {"tick_period_ms": s["tick_period_ms"], "overruns": s["overruns"], "frames": s["frames"],
            "rates_hz": {k: v / window_s for k, v in counts.items()}}  # fmt: skip


def lockstep_free(duration_wall_s: float) -> float:
    with SitlProcessHandle("--clock", "lockstep", "--no-camera", "--start-ned", "0", "0", "-30") as h:
        link = SimLink(h.ports.zenoh_endpoint)
        conn = mc.connect(h.ports.offboard)  # a scripted client on the link, consuming telemetry
        t_sim0, t0 = link.latest().t_s, time.monotonic()
        while time.monotonic() - t0 < duration_wall_s:
            conn.recv_match(blocking=True, timeout=0.1)
        rate = (link.latest().t_s - t_sim0) / (time.monotonic() - t0)
        conn.close()
        link.close()
    return rate


def lockstep_handshake(n_frames: int) -> dict:
    with SitlProcessHandle("--clock", "lockstep", "--start-ned", "0", "0", "-30") as h:
        link = SimLink(h.ports.zenoh_endpoint)
        conn = mc.connect(h.ports.offboard)
        stamps: list[int] = []
        done = threading.Event()

        def on_frame(sample) -> None:
            hdr = CameraFrame.from_wire(sample.payload.to_bytes(), sample.attachment.to_bytes()).header
            mc.velocity_setpoint(conn, 0.5, 0.0, 0.0)
            ack = FrameAck(
                hdr.seq, hdr.stamp_us, setpoint_seq=hdr.seq, vel_ned_m_s=(0.5, 0.0, 0.0), yaw_deg=0.0
            )
            link.session.put(link.keys.sim_frame_ack, ack.encode())
            stamps.append(hdr.stamp_us)
            if len(stamps) >= n_frames:
                done.set()

        sub = link.session.declare_subscriber(link.keys.camera_image, on_frame)
        time.sleep(3.0)  # let the first (pre-subscription) frame's wait expire
        stamps.clear()  # (a fast SITL may have sent n_frames already: count afresh from here)
        done.clear()
        t0 = time.monotonic()
        done.wait(300.0)
        wall = time.monotonic() - t0
        sub.undeclare()
        conn.close()
        link.close()
    sim = (stamps[-1] - stamps[0]) * 1e-6
    return {
        "frames": len(stamps),
        "sim_s_per_wall_s": sim / wall,
        "frames_per_wall_s": (len(stamps) - 1) / wall,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default=None, help="write the figures here")
    ap.add_argument("--duration-s", type=float, default=20.0, help="measurement window per realtime run")
    args = ap.parse_args(argv)
    configured = load_sitl_config().mavlink.rates_hz.model_dump()
    rt_base = realtime_run(args.duration_s, camera=False)
    rt_cam = realtime_run(args.duration_s, camera=True)
    free = lockstep_free(args.duration_s / 2)
    hs = lockstep_handshake(100)
    rates = {k: {"configured_hz": v, "measured_hz": round(rt_base["rates_hz"].get(k, 0.0), 2)}
             for k, v in configured.items()}  # fmt: skip
    rates["HEARTBEAT"] = {
        "configured_hz": 1.0,
        "measured_hz": round(rt_base["rates_hz"].get("HEARTBEAT", 0.0), 2),
    }
    out = {
        "realtime_no_camera": {k: rt_base[k] for k in ("tick_period_ms", "overruns")},
        "realtime_camera": {k: rt_cam[k] for k in ("tick_period_ms", "overruns", "frames")},
        "camera_p99_over_baseline": rt_cam["tick_period_ms"]["p99"] / rt_base["tick_period_ms"]["p99"],
        "lockstep_no_camera_sim_s_per_wall_s": free,
        "lockstep_camera_handshake": hs,
        "mavlink_rates": rates,
    }
    print(f"{'realtime tick period (target 5.00 ms)':44s} p50 {rt_base['tick_period_ms']['p50']:.2f} ms  "
          f"p99 {rt_base['tick_period_ms']['p99']:.2f} ms (no camera, baseline)")  # fmt: skip
    print(f"{'':44s} p50 {rt_cam['tick_period_ms']['p50']:.2f} ms  p99 {rt_cam['tick_period_ms']['p99']:.2f} ms "
          f"(camera on: x{out['camera_p99_over_baseline']:.2f} of baseline p99)")  # fmt: skip
    print(f"{'lockstep, no camera':44s} {free:.2f} sim s / wall s (realtime = 1.00)")
    print(f"{'lockstep, camera + acking client':44s} {hs['sim_s_per_wall_s']:.2f} sim s / wall s, "
          f"{hs['frames_per_wall_s']:.1f} frames / wall s")  # fmt: skip
    for k, v in rates.items():
        print(f"  {k:24s} configured {v['configured_hz']:6.1f} Hz  measured {v['measured_hz']:6.1f} Hz")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
