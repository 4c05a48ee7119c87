"""The camera server (``python -m sitl.camera serve``) fed by a scripted MAVLink autopilot on loopback.

A real server process on free ports; the test plays the autopilot (pymavlink on UDP) and a Zenoh
subscriber. Checks: frames at the camera rate stamped on the autopilot's clock; pose-stream loss stops
publishing (no frame stamped after the last pose, none while stale) and it resumes when poses return;
garbage and bad-CRC datagrams are dropped and counted without disturbing the stream.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from msgs.camera import CameraFrame  # noqa: E402
from msgs.keys import Keys  # noqa: E402
from msgs.sim import SimTruth  # noqa: E402
from msgs.zenoh_session import connect_peer  # noqa: E402
from sitl.camera.geometry import euler_to_quat  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
KEYS = Keys.for_instance(0)
POSE_RATE_HZ = 30.0
CAMERA_PERIOD_US = 100_000  # configs/camera.yaml: 10 Hz


def _free(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``python -m sitl.camera serve`` as a child process; always terminated, then killed."""

    def __init__(self, tmp: Path, *extra: str, mav_port: int | None = None) -> None:
        self.mav_port, self.zenoh_port = mav_port or _free(socket.SOCK_DGRAM), _free(socket.SOCK_STREAM)
        self.stats_path = tmp / "serve_stats.json"
        self.err = (tmp / "serve.err").open("w")
        cmd = [sys.executable, "-m", "sitl.camera", "serve", "--pose-from", f"udpin:127.0.0.1:{self.mav_port}",
               "--zenoh-port", str(self.zenoh_port), "--stats-out", str(self.stats_path), *extra]  # fmt: skip
        env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
        self.p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=self.err, text=True, env=env)
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            line = self.p.stdout.readline()
            if line.strip() == "CAMERA READY":
                return
            if not line and self.p.poll() is not None:
                break
        self.stop()
        raise AssertionError(f"camera server not ready: {(tmp / 'serve.err').read_text()[-2000:]}")

    def stop(self) -> dict:
        if self.p.poll() is None:
            self.p.terminate()
            try:
                self.p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.p.kill()
                self.p.wait(timeout=5)
        self.err.close()
        return json.loads(self.stats_path.read_text()) if self.stats_path.exists() else {}


class Frames:
    """A Zenoh peer connected to an endpoint: every camera frame (wall receipt time, header) and truth."""

    def __init__(self, endpoint: str) -> None:
        self.session = connect_peer(endpoint)
        self.frames: list[tuple[float, CameraFrame]] = []
        self.truths: list[SimTruth] = []
        self.lock = threading.Lock()

        def _frame(s: zenoh.Sample) -> None:
            f = CameraFrame.from_wire(s.payload.to_bytes(), s.attachment.to_bytes())
            with self.lock:
                self.frames.append((time.monotonic(), f))

        def _truth(s: zenoh.Sample) -> None:
            with self.lock:
                self.truths.append(SimTruth.decode(s.payload.to_bytes()))

        self._subs = [self.session.declare_subscriber(KEYS.camera_image, _frame),
                      self.session.declare_subscriber(KEYS.sim_truth, _truth)]  # fmt: skip

    def since(self, wall_s: float) -> list[CameraFrame]:
        with self.lock:
            return [f for t, f in self.frames if t >= wall_s]

    def close(self) -> None:
        self.session.close()


class ScriptedAutopilot:
    """Heartbeat, LOCAL_POSITION_NED and ATTITUDE_QUATERNION at 30 Hz from a hover, on its own clock."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1,
                                               dialect="common")  # fmt: skip
        self.t0 = time.monotonic()
        self.q = euler_to_quat(0.0, 0.0, np.deg2rad(30.0))
        self.last_ms = 0

    def poses(self, duration_s: float) -> None:
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            ms = int((time.monotonic() - self.t0) * 1000) + 1000
            self.conn.mav.heartbeat_send(2, 12, 129, 4 << 16 | 3 << 24, 4)
            self.conn.mav.local_position_ned_send(ms, 3.0, -2.0, -25.0, 0.0, 0.0, 0.0)
            self.conn.mav.attitude_quaternion_send(ms, *map(float, self.q), 0.0, 0.0, 0.0)
            self.conn.mav.extended_sys_state_send(1, 2)
            self.last_ms = ms
            time.sleep(1.0 / POSE_RATE_HZ)

    def garbage(self, rng: np.random.Generator, n: int) -> int:
        """``n`` random datagrams and ``n`` LOCAL_POSITION_NED with a broken CRC; returns how many bad ones."""
        sock = self.conn.port
        for _ in range(n):
            sock.sendto(rng.integers(0, 256, size=int(rng.integers(1, 64)), dtype=np.uint8).tobytes(),
                        self.conn.destination_addr)  # fmt: skip
            msg = self.conn.mav.local_position_ned_encode(self.last_ms, 99.0, 99.0, -5.0, 0.0, 0.0, 0.0)
            buf = bytearray(msg.pack(self.conn.mav))
            buf[-1] ^= 0xFF
            sock.sendto(bytes(buf), self.conn.destination_addr)
            time.sleep(0.01)
        return 2 * n

    def close(self) -> None:
        self.conn.close()


@pytest.fixture
def rig(tmp_path):
    server = Server(tmp_path)
    frames = Frames(f"tcp/127.0.0.1:{server.zenoh_port}")
    ap = ScriptedAutopilot(server.mav_port)
    try:
        yield server, frames, ap
    finally:
        ap.close()
        frames.close()
        server.stop()


def test_loss_stops_and_resumes_malformed_counted(rig):
    server, frames, ap = rig
    time.sleep(1.0)  # the subscriber's session is connected
    t_a = time.monotonic()
    ap.poses(2.5)
    last_a_us = ap.last_ms * 1000
    a = frames.since(t_a)
    stamps = [f.header.stamp_us for f in a]
    assert len(a) >= 10, f"only {len(a)} frames in 2.5 s at 10 Hz"
    assert all(s % CAMERA_PERIOD_US == 0 for s in stamps), stamps
    assert np.all(np.diff(stamps) > 0), stamps  # in order; a frame late under load is skipped, never queued
    assert [f.header.seq for f in a] == [s // CAMERA_PERIOD_US for s in stamps]

    n_bad = ap.garbage(np.random.default_rng(3), 40)  # the pose stream is silent meanwhile
    time.sleep(0.8)
    t_quiet = time.monotonic()
    time.sleep(1.0)
    with frames.lock:
        late = [f for _, f in frames.frames if f.header.stamp_us > last_a_us]
    assert late == [], "a frame stamped after the last pose (a stale or invented frame)"
    assert frames.since(t_quiet) == [], "frames kept coming with the pose stream gone"

    t_c = time.monotonic()
    ap.poses(2.0)
    c = frames.since(t_c)
    assert len(c) >= 8, f"publishing did not resume ({len(c)} frames)"
    assert min(f.header.stamp_us for f in c) > last_a_us
    with frames.lock:
        truths = list(frames.truths)
    assert truths and all(t.pos_ned_m == pytest.approx((3.0, -2.0, -25.0), abs=1e-4) for t in truths), (
        "a broken-CRC pose reached the truth"
    )
    assert truths[-1].armed and truths[-1].mode == "hold" and not truths[-1].landed
    stats = server.stop()
    assert stats["malformed"] >= n_bad // 2 + 1, stats  # every bad-CRC message, plus the garbage
    assert stats["stale_periods"] >= 1 and stats["frames"] >= len(frames.since(0.0)), stats


def _decode(f: CameraFrame) -> np.ndarray:
    import cv2

    return cv2.imdecode(np.frombuffer(f.payload, np.uint8), cv2.IMREAD_COLOR).astype(np.int16)


# Both sides render frame k at t_k with the same seed; the server's pose is the MAVLink float32 pose
# interpolated to t_k, so differences are sub-centimetre geometry plus JPEG re-quantisation.
MAX_MEAN_ABS_DIFF = 0.5  # grey levels (of 255), mean over the image (measured: 0.02)
MAX_P99_ABS_DIFF = 4  # grey levels, 99th percentile (measured: 1)


def test_frames_match_the_sitl_rendering(tmp_path):
    from tests.sitl_harness import SitlPorts, SitlProcessHandle

    mav_port = _free(socket.SOCK_DGRAM)
    ports = SitlPorts(gcs=mav_port)
    booted: list[Server] = []  # the server boots while the SITL does (both take seconds)
    boot = threading.Thread(target=lambda: booted.append(Server(tmp_path, mav_port=mav_port)))
    boot.start()
    own = served = None
    try:
        with SitlProcessHandle(
            "--start-ned", "3", "-2", "-25", "--yaw-deg", "30", "--seed", "0", ports=ports
        ):
            boot.join()
            assert booted, "camera server did not start"
            own, served = Frames(ports.zenoh_endpoint), Frames(f"tcp/127.0.0.1:{booted[0].zenoh_port}")
            time.sleep(3.5)
            with own.lock, served.lock:
                a = {f.header.stamp_us: f for _, f in own.frames}
                b = {f.header.stamp_us: f for _, f in served.frames}
    finally:
        for fr in (own, served):
            if fr is not None:
                fr.close()
        boot.join()
        for server in booted:
            server.stop()
    common = sorted(set(a) & set(b))
    assert len(common) >= 8, f"{len(common)} frames with equal stamps (sitl {len(a)}, server {len(b)})"
    worst = (0.0, 0.0)
    for stamp in common:
        d = np.abs(_decode(a[stamp]) - _decode(b[stamp]))
        worst = (max(worst[0], float(d.mean())), max(worst[1], float(np.percentile(d, 99))))
        assert d.mean() <= MAX_MEAN_ABS_DIFF and np.percentile(d, 99) <= MAX_P99_ABS_DIFF, (stamp, worst)
    print(
        f"{len(common)} frames compared: worst mean |diff| {worst[0]:.3f}, worst p99 {worst[1]:.1f} grey levels"
    )
