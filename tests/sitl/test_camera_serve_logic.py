"""The camera server's pose logic (``sitl.camera.serve.PoseStream``), on real MAVLink bytes, no sockets.

Frames fall on multiples of the camera period on the autopilot's clock, from the pose interpolated to
that instant; a stream that stops, or a clock that jumps back (a reboot), never yields an old frame.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from msgs.config import ConfigError
from sitl.camera.geometry import euler_to_quat
from sitl.camera.serve import PoseStream, load_serve_config, truth_from

PERIOD_S = 0.1


class Wire:
    """Encode as system ``sysid`` would, parse as the server does (through real MAVLink 2 bytes)."""

    def __init__(self, sysid: int = 1) -> None:
        self.tx = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=1)
        self.rx = mavlink2.MAVLink(None)

    def __call__(self, msg):
        return self.rx.parse_char(msg.pack(self.tx))


def feed_pose(
    stream: PoseStream, wire: Wire, t_ms: int, north_m: float, yaw_rad: float, wall_s: float
) -> None:
    q = euler_to_quat(0.0, 0.0, yaw_rad)
    stream.on_message(
        wire(wire.tx.local_position_ned_encode(t_ms, north_m, 0.0, -20.0, 2.0, 0.0, 0.0)), wall_s
    )
    stream.on_message(wire(wire.tx.attitude_quaternion_encode(t_ms, *map(float, q), 0.0, 0.0, 0.0)), wall_s)


def test_frame_times_and_interpolated_pose():
    s, w = PoseStream(None, stale_after_s=0.5, max_skew_s=0.2), Wire()
    frames = []
    for i in range(40):  # 30 Hz poses, north moving at 2 m/s, yaw turning at 0.3 rad/s
        t_ms = 1000 + round(i * 1000 / 30)
        feed_pose(s, w, t_ms, 2.0 * t_ms / 1000, 0.3 * t_ms / 1000, wall_s=i / 30)
        due = s.due_frame(PERIOD_S, wall_s=i / 30)
        if due is not None:
            frames.append(due)
    ks = [k for k, _ in frames]
    assert ks == list(range(ks[0], ks[0] + len(ks))) and len(ks) >= 12
    for k, pose in frames:
        t = k * PERIOD_S
        assert pose.t_s == pytest.approx(t)
        assert pose.pos_ned_m[0] == pytest.approx(2.0 * t, abs=1e-4)  # interpolated, not the newest sample
        yaw = math.atan2(2 * (pose.quat_wxyz[0] * pose.quat_wxyz[3]), 1 - 2 * pose.quat_wxyz[3] ** 2)
        assert yaw == pytest.approx(0.3 * t, abs=1e-3)


def test_stale_stream_and_clock_reset_give_no_old_frames():
    s, w = PoseStream(None, stale_after_s=0.5, max_skew_s=0.2), Wire()
    feed_pose(s, w, 2000, 0.0, 0.0, wall_s=0.0)
    assert s.due_frame(PERIOD_S, wall_s=0.0) is not None
    assert s.due_frame(PERIOD_S, wall_s=0.6) is None  # stale: nothing, not even the pending frame
    feed_pose(s, w, 5000, 1.0, 0.0, wall_s=3.0)  # back after 3 s: the current frame, no backlog
    k, _ = s.due_frame(PERIOD_S, wall_s=3.0)
    assert k == 50 and s.counts["skipped_frames"] >= 29
    feed_pose(s, w, 300, 1.0, 0.0, wall_s=3.1)  # the autopilot rebooted: its clock starts again
    k, pose = s.due_frame(PERIOD_S, wall_s=3.1)
    assert (k, s.counts["clock_reset"]) == (3, 1) and pose.t_s == pytest.approx(0.3)


def test_other_systems_invalid_values_and_telemetry_truth():
    s, w, other = PoseStream(None, 0.5, 0.2), Wire(1), Wire(7)
    s.on_message(w(w.tx.heartbeat_encode(2, 12, 129, (4 << 16) | (3 << 24), 4)), 0.0)  # PX4, armed, Hold
    s.on_message(other(other.tx.local_position_ned_encode(900, 50.0, 50.0, -5.0, 0, 0, 0)), 0.0)
    s.on_message(w(w.tx.local_position_ned_encode(1000, math.nan, 0.0, -5.0, 0, 0, 0)), 0.0)
    s.on_message(w(w.tx.attitude_quaternion_encode(1000, 0.0, 0.0, 0.0, 0.0, 0, 0, 0)), 0.0)
    assert s.counts["other_system"] == 1 and s.counts["invalid"] == 2 and s.latest() is None
    s.on_message(w(w.tx.attitude_encode(1000, 0.0, 0.0, 0.5, 0, 0, 0)), 0.0)  # ATTITUDE only: the fallback
    s.on_message(w(w.tx.local_position_ned_encode(1000, 3.0, -2.0, -1.2, 0, 0, 0)), 0.0)
    s.on_message(w(w.tx.extended_sys_state_encode(3, 1)), 0.0)
    tr = truth_from(s, (0.0, 0.0, 0.0), None, None, "day")
    assert tr.pos_ned_m == pytest.approx((3.0, -2.0, -1.2)) and tr.landed and tr.armed and tr.mode == "hold"
    assert np.allclose(tr.quat_wxyz, euler_to_quat(0.0, 0.0, 0.5))


def test_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="stale_after_s"):
        load_serve_config(None, {"stale_after_s": -1.0})
    with pytest.raises(ConfigError, match="pad_offset_ned_m"):
        load_serve_config(None, {"pad_offset_ned_m": (0.0, 1.0)})
