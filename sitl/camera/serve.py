"""Camera server for an external autopilot: render the belly camera from the pose the autopilot reports.

    python -m sitl.camera serve --pose-from udpin:0.0.0.0:14550 [--condition C] [--instance N]
        [--world configs/world.yaml] [--zenoh-port P] [--pad-offset-ned N E D]

Hardware-in-the-loop: PX4 (SITL/SIH or on the bench) flies; this process listens to its MAVLink stream
(any pymavlink URL), takes LOCAL_POSITION_NED and ATTITUDE_QUATERNION (ATTITUDE as a fallback), and
publishes frames on the public camera contract (msgs/camera.py) plus ``sim/truth`` computed from the
same telemetry (landed from EXTENDED_SYS_STATE, armed and mode from HEARTBEAT), so a ground station can
score a landing. It never sends anything to the autopilot.

Frames are due at multiples of the camera period on the autopilot's clock (``time_boot_ms``): frame k
is captured at t_k = k / rate, rendered once the pose stream has passed t_k, from the pose interpolated
to t_k (so its stamp and its noise are those the SITL's own renderer gives frame k). Simplified: the
pose is the autopilot's estimate, not the true state (exactly what a bench setup can offer).

When no pose has arrived for ``stale_after_s`` (wall clock) publishing stops (never a stale frame); it
resumes with the next fresh pose. Datagrams that do not parse (bad CRC, garbage) are dropped and
counted; so are messages with non-finite fields.
"""

from __future__ import annotations

import json
import logging
import math
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from pydantic import Field

from msgs.config import FrozenConfig, load_config
from msgs.keys import Keys, instance_ports
from msgs.sim import SimTruth
from sitl.autopilot.modes import decode_custom_mode, mode_from_px4
from sitl.camera.geometry import euler_to_quat

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported: PX4 speaks MAVLink 2
log = logging.getLogger(__name__)

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SERVE_CONFIG = REPO_ROOT / "configs" / "camera_serve.yaml"
MAV_AUTOPILOT_INVALID = 8
MAV_TYPE_GCS = 6
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_LANDED_STATE_ON_GROUND = 1
POSE_TYPES = ("LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "ATTITUDE")


class ServeConfig(FrozenConfig):
    """``configs/camera_serve.yaml``: the camera server's link, clock and output settings."""

    pose_from: str = Field("udpin:0.0.0.0:14550", description="pymavlink URL of the autopilot's stream")
    instance: int = Field(0, ge=0, le=9, description="vehicle instance N: keys vtol/{N+1}, Zenoh 7447+N")
    zenoh_port: int | None = Field(None, ge=1, le=65535, description="Zenoh listen port (default 7447+N)")
    zenoh_host: str = Field("127.0.0.1", description="Zenoh listen address")
    sysid: int | None = Field(None, ge=1, le=255, description="autopilot system id (default: the first seen)")
    condition: str = Field("day", description="camera condition preset")
    seed: int = Field(0, ge=0, description="noise and weather seed (same as the SITL's for equal frames)")
    camera_config: str | None = Field(None, description="camera YAML (default configs/camera.yaml)")
    world_config: str | None = Field(None, description="world YAML (default configs/world.yaml)")
    pad_offset_ned_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="the pad in the autopilot's local NED frame, m"
    )
    stale_after_s: float = Field(
        0.5, gt=0.0, le=10.0, description="pose age (wall clock) that stops frames, s"
    )
    max_pose_skew_s: float = Field(0.2, gt=0.0, le=2.0, description="largest position/attitude time gap, s")
    truth_rate_hz: float = Field(20.0, gt=0.0, le=200.0, description="sim/truth rate (wall clock), Hz")


def load_serve_config(path: str | Path | None = None, overrides: dict | None = None) -> ServeConfig:
    p = path if path is not None else (DEFAULT_SERVE_CONFIG if DEFAULT_SERVE_CONFIG.is_file() else None)
    return load_config(ServeConfig, p, overrides)


@dataclass(frozen=True)
class Sample:
    """One timestamped reading: ``t_s`` on the autopilot's clock, ``wall_s`` when it was received."""

    t_s: float
    wall_s: float
    value: np.ndarray  # position+velocity (6,) or quaternion+rates (7,)


@dataclass(frozen=True)
class Pose:
    """The vehicle pose at ``t_s`` (autopilot clock), local NED, SI."""

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    quat_wxyz: np.ndarray
    omega_body_rad_s: np.ndarray
    received_wall_s: float  # receipt of the newest message this pose was built from


def _interp(a: Sample | None, b: Sample, t_s: float) -> np.ndarray:
    if a is None or b.t_s <= a.t_s or t_s >= b.t_s:
        return b.value
    w = min(max((t_s - a.t_s) / (b.t_s - a.t_s), 0.0), 1.0)
    return (1.0 - w) * a.value + w * b.value


class PoseStream:
    """What the autopilot has told us: the latest two position and attitude samples, armed, mode, landed.

    Free of I/O: ``on_message(msg, wall_s)`` takes a pymavlink message; ``due_frame(period_s, wall_s)``
    says whether a new frame time has been passed and returns the pose interpolated to it."""

    def __init__(self, sysid: int | None, stale_after_s: float, max_skew_s: float) -> None:
        self.sysid = sysid
        self.stale_after_s, self.max_skew_s = stale_after_s, max_skew_s
        self.pos: tuple[Sample | None, Sample | None] = (None, None)
        self.att: tuple[Sample | None, Sample | None] = (None, None)
        self._quat_seen_wall_s = -math.inf
        self.armed = False
        self.mode = "unknown"
        self.landed = False
        self.height_agl_m: float | None = None
        self.next_frame_k: int | None = None
        self.counts: dict[str, int] = {"invalid": 0, "other_system": 0, "clock_reset": 0, "skipped_frames": 0}

    # ---- input ---------------------------------------------------------------------------------
    def on_message(self, msg, wall_s: float) -> None:
        kind = msg.get_type()
        src = msg.get_srcSystem()
        if kind == "HEARTBEAT":
            if msg.autopilot == MAV_AUTOPILOT_INVALID or msg.type == MAV_TYPE_GCS:
                return
            if self.sysid is None:
                self.sysid = src
                log.info("following autopilot system %d", src)
        if self.sysid is None and kind in POSE_TYPES:
            self.sysid = src
        if self.sysid is None:  # nothing from an autopilot yet: nothing to follow
            return
        if src != self.sysid:
            self.counts["other_system"] += 1
            return
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is not None:
            handler(msg, wall_s)

    def _push(self, which: str, t_s: float, wall_s: float, value: list[float]) -> None:
        v = np.asarray(value, dtype=np.float64)
        if not np.all(np.isfinite(v)) or not math.isfinite(t_s):
            self.counts["invalid"] += 1
            return
        prev, cur = getattr(self, which)
        if cur is not None and t_s < cur.t_s - 1e-6:  # the autopilot rebooted (or the SITL reset its clock)
            self.counts["clock_reset"] += 1
            self.pos = self.att = (None, None)
            self.next_frame_k = None
            prev = cur = None
        if cur is not None and t_s <= cur.t_s:  # a duplicate stamp: keep the newer reading
            setattr(self, which, (prev, Sample(t_s, wall_s, v)))
            return
        setattr(self, which, (cur, Sample(t_s, wall_s, v)))

    def _on_local_position_ned(self, m, wall_s: float) -> None:
        self._push("pos", m.time_boot_ms * 1e-3, wall_s, [m.x, m.y, m.z, m.vx, m.vy, m.vz])

    def _on_attitude_quaternion(self, m, wall_s: float) -> None:
        q = np.array([m.q1, m.q2, m.q3, m.q4], dtype=np.float64)
        n = float(np.linalg.norm(q)) if np.all(np.isfinite(q)) else 0.0
        if not 0.5 < n < 1.5:
            self.counts["invalid"] += 1
            return
        self._quat_seen_wall_s = wall_s
        self._push("att", m.time_boot_ms * 1e-3, wall_s, [*(q / n), m.rollspeed, m.pitchspeed, m.yawspeed])

    def _on_attitude(self, m, wall_s: float) -> None:
        if wall_s - self._quat_seen_wall_s < 1.0:  # the quaternion stream is alive: it is the one we use
            return
        q = euler_to_quat(m.roll, m.pitch, m.yaw)
        self._push("att", m.time_boot_ms * 1e-3, wall_s, [*q, m.rollspeed, m.pitchspeed, m.yawspeed])

    def _on_heartbeat(self, m, wall_s: float) -> None:
        self.armed = bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)
        main, sub = decode_custom_mode(m.custom_mode)
        fm = mode_from_px4(main, sub) if m.autopilot == 12 else None
        self.mode = fm.label if fm is not None else f"custom_{main}_{sub}"

    def _on_extended_sys_state(self, m, wall_s: float) -> None:
        self.landed = m.landed_state == MAV_LANDED_STATE_ON_GROUND

    def _on_distance_sensor(self, m, wall_s: float) -> None:
        d_m = m.current_distance * 0.01
        if m.min_distance <= m.current_distance <= m.max_distance:
            self.height_agl_m = d_m

    # ---- output --------------------------------------------------------------------------------
    def fresh(self, wall_s: float) -> bool:
        """Both streams alive (received within ``stale_after_s``) and close in time to each other."""
        p, a = self.pos[1], self.att[1]
        if p is None or a is None:
            return False
        if wall_s - p.wall_s > self.stale_after_s or wall_s - a.wall_s > self.stale_after_s:
            return False
        return abs(p.t_s - a.t_s) <= self.max_skew_s

    def pose_at(self, t_s: float) -> Pose:
        (p0, p1), (a0, a1) = self.pos, self.att
        assert p1 is not None and a1 is not None
        pv = _interp(p0, p1, t_s)
        av = _interp(a0, a1, t_s)
        q = av[:4] / np.linalg.norm(av[:4])  # nlerp: exact enough between samples a few ms apart
        return Pose(t_s, pv[:3], pv[3:], q, av[4:], max(p1.wall_s, a1.wall_s))

    def latest(self) -> Pose | None:
        if self.pos[1] is None or self.att[1] is None:
            return None
        return self.pose_at(max(self.pos[1].t_s, self.att[1].t_s))

    def due_frame(self, period_s: float, wall_s: float) -> tuple[int, Pose] | None:
        """(k, pose at k * period) when both streams have reached the next frame time, else None."""
        if not self.fresh(wall_s):
            return None
        t_now = min(self.pos[1].t_s, self.att[1].t_s)
        k_now = math.floor(t_now / period_s + 1e-6)
        if self.next_frame_k is None or k_now - self.next_frame_k > 1:  # (re)start or a gap: no old frames
            if self.next_frame_k is not None:
                self.counts["skipped_frames"] += k_now - self.next_frame_k
            self.next_frame_k = k_now
        if k_now < self.next_frame_k:
            return None
        k = self.next_frame_k
        self.next_frame_k = k + 1
        return k, self.pose_at(k * period_s)


def truth_from(stream: PoseStream, pad_ned_m, box, frame_seq: int | None, condition: str) -> SimTruth | None:
    """``sim/truth`` from the telemetry (the autopilot's estimate stands in for the truth)."""
    pose = stream.latest()
    if pose is None:
        return None
    return SimTruth(
        t_s=pose.t_s,
        pos_ned_m=tuple(float(x) for x in pose.pos_ned_m),
        vel_ned_m_s=tuple(float(x) for x in pose.vel_ned_m_s),
        quat_wxyz=tuple(float(x) for x in pose.quat_wxyz),
        landed=stream.landed,
        armed=stream.armed,
        mode=stream.mode,
        pad_ned_m=tuple(float(x) for x in pad_ned_m),
        pad_box_px=box,
        frame_seq=frame_seq,
        condition=condition,
    )


class CameraServer:
    """The I/O edge: a pymavlink connection in, a Zenoh peer out, rendering in the loop thread."""

    def __init__(self, cfg: ServeConfig) -> None:
        import zenoh
        from pymavlink import mavutil

        from msgs.zenoh_session import open_peer
        from sitl.camera.renderer import Camera

        self.cfg = cfg
        self.keys = Keys.for_instance(cfg.instance)
        port = cfg.zenoh_port or instance_ports(cfg.instance).zenoh_port
        self.camera = Camera.from_config(cfg.camera_config, cfg.world_config, cfg.condition, cfg.seed)
        self.world_pad_ned_m = np.asarray(self.camera.pad_ned_m, dtype=float)
        self.pad_local_ned_m = np.asarray(cfg.pad_offset_ned_m, dtype=float)
        self.stream = PoseStream(cfg.sysid, cfg.stale_after_s, cfg.max_pose_skew_s)
        self.conn = mavutil.mavlink_connection(
            cfg.pose_from, source_system=255, source_component=191, dialect="common"
        )
        try:
            self.session = open_peer(listen=[f"tcp/{cfg.zenoh_host}:{port}"])
        except Exception:
            self.conn.close()
            raise
        self._image = self.session.declare_publisher(
            self.keys.camera_image, congestion_control=zenoh.CongestionControl.DROP, express=True
        )
        self._truth = self.session.declare_publisher(self.keys.sim_truth)
        self.period_s = 1.0 / self.camera.rate_hz
        self.camera.render([0.0, 0.0, -30.0], [1.0, 0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3, 0.0)  # warm caches
        self.counts: dict[str, int] = {
            "messages": 0,
            "malformed": 0,
            "frames": 0,
            "stale_periods": 0,
            "render_errors": 0,
        }
        self.latency_s: list[float] = []
        self._box: tuple[float, float, float, float] | None = None
        self._frame_seq: int | None = None
        self._was_fresh = False
        self._next_truth_wall_s = 0.0
        log.info("camera server: MAVLink %s -> Zenoh tcp/%s:%d %s", cfg.pose_from, cfg.zenoh_host, port,
                 self.keys.camera_image)  # fmt: skip

    def _read(self, timeout_s: float) -> None:
        """Everything waiting on the link (the first read may block up to ``timeout_s``)."""
        block = True
        while True:
            try:
                msg = self.conn.recv_match(blocking=block, timeout=timeout_s)
            except Exception as exc:  # pymavlink raises on some garbage instead of returning BAD_DATA
                self.counts["malformed"] += 1
                log.debug("dropped an unreadable datagram: %s", exc)
                continue
            if msg is None:
                return
            block = False
            if msg.get_type() == "BAD_DATA":
                self.counts["malformed"] += 1
                continue
            self.counts["messages"] += 1
            try:
                self.stream.on_message(msg, time.monotonic())
            except (AttributeError, TypeError, ValueError) as exc:
                self.counts["malformed"] += 1
                log.debug("dropped %s: %s", msg.get_type(), exc)

    def _render_due(self) -> None:
        due = self.stream.due_frame(self.period_s, time.monotonic())
        if due is None:
            return
        k, pose = due
        world_pos = pose.pos_ned_m - self.pad_local_ned_m + self.world_pad_ned_m
        frame = self.camera.render(
            world_pos, pose.quat_wxyz, pose.vel_ned_m_s, pose.omega_body_rad_s, pose.t_s
        )
        payload, hdr = self.camera.encode(frame, k, int(round(pose.t_s * 1e6)))
        self._image.put(payload, attachment=hdr.encode())
        self.latency_s.append(time.monotonic() - pose.received_wall_s)
        self.counts["frames"] += 1
        self._box, self._frame_seq = frame.pad_box_px, k

    def _publish_truth(self, wall_s: float) -> None:
        if wall_s < self._next_truth_wall_s:
            return
        self._next_truth_wall_s = wall_s + 1.0 / self.cfg.truth_rate_hz
        truth = truth_from(self.stream, self.pad_local_ned_m, self._box, self._frame_seq, self.cfg.condition)
        if truth is not None:
            self._truth.put(truth.encode())

    def step(self, timeout_s: float = 0.01) -> None:
        """One loop iteration: read the link, render a due frame, publish truth while the pose is fresh."""
        self._read(timeout_s)
        wall = time.monotonic()
        fresh = self.stream.fresh(wall)
        if fresh != self._was_fresh:
            log.info("pose stream %s", "fresh: publishing" if fresh else "stale: not publishing")
            self.counts["stale_periods"] += 0 if fresh else 1
            self._was_fresh = fresh
        if fresh:
            try:
                self._render_due()
            except (ValueError, RuntimeError, cv2.error) as exc:  # a bad pose must not stop the server
                self.counts["render_errors"] += 1
                log.warning("frame not rendered: %s", exc)
            self._publish_truth(wall)

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.step()

    def stats(self) -> dict:
        lat = np.array(self.latency_s) * 1e3 if self.latency_s else np.zeros(0)
        pct = {f"p{q}": float(np.percentile(lat, q)) for q in (50, 99)} if lat.size else {}
        return {**self.counts, **self.stream.counts, "pose_to_frame_ms": {**pct, "n": int(lat.size)}}

    def write_stats(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.stats(), indent=2))

    def close(self) -> None:
        self._image.undeclare()
        self._truth.undeclare()
        self.session.close()
        self.conn.close()
