"""Clock modes and the lockstep handshake between the simulator and the companion.

In ``lockstep`` the simulator publishes camera frame k at sim time t_k and then holds the physics at
t_k (MAVLink I/O, commands and wall-clock heartbeats keep running) until the companion publishes a
``FrameAck`` for seq k on ``vtol/{id}/sim/lockstep/ack``, or a bounded wall-clock wait expires (counted
as a dropped frame). The companion acknowledges every frame it has finished acting on:

- ``setpoint_seq`` counts the offboard setpoints the companion has *decided* (not re-sends); ``None``
  when it has not sent any setpoint for this frame (not in offboard).
- ``vel_ned_m_s`` / ``yaw_deg`` / ``yawspeed_deg_s`` echo the setpoint it sent for this frame, exactly
  as the float32 values that go on the wire. The simulator holds until the newest SET_POSITION_TARGET
  it has received equals that echo, then latches it for the interval [t_k, t_{k+1}). A setpoint that
  MAVSDK re-sends on its own wall clock carries the same values, so it changes nothing; one left over
  from frame k-1 does not match and is never taken for fresh.
- Any MAVLink commands the companion issued for frame k (arm, offboard start, land) have completed
  (MAVSDK awaited their COMMAND_ACK) before it acknowledges, so they take effect at t_k.

The simulator also sends its telemetry for t_k before it publishes frame k, so a companion that waits for
telemetry stamped at or after the frame's ``stamp_us`` sees the pose the frame was rendered from.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from msgs import _json


def elapsed_s(now_s: float, since_s: float) -> float:
    """``now_s - since_s`` rounded to the microsecond, the resolution of every stamp on these links.

    Times are large floats (seconds since boot, monotonic across resets), so the plain difference of
    two instants a whole number of frames apart differs in its last bits with where the trial sits on
    the clock (27.7 - 22.0 != 53.7 - 48.0), and a timer compared against a threshold of the same
    whole number (lost after 1.0 s, disarm after 2.0 s) would fire one frame early or late depending
    on it. Rounded, the same trial replays alike at any sim time."""
    return round(now_s - since_s, 6)


class ClockMode(StrEnum):
    REALTIME = "realtime"
    LOCKSTEP = "lockstep"


_F32 = struct.Struct("<f")


def as_f32(x: float) -> float:
    """The value a float takes on the MAVLink wire (float32), for exact comparisons.

    Packed as a C float (round to nearest, as numpy's cast; a third of its cost); beyond float32's
    range numpy's answer (infinity)."""
    try:
        return _F32.unpack(_F32.pack(x))[0]
    except OverflowError:
        return float(np.float32(x))


@dataclass(frozen=True)
class FrameAck:
    seq: int
    stamp_us: int
    setpoint_seq: int | None = None
    vel_ned_m_s: tuple[float, float, float] | None = None
    yaw_deg: float | None = None
    yawspeed_deg_s: float | None = None
    body_frame: bool = False  # True: vel is forward/right/down and yawspeed is set (VelocityBodyYawspeed)

    def encode(self) -> bytes:
        return _json.dumps(
            {
                "seq": self.seq,
                "stamp_us": self.stamp_us,
                "setpoint_seq": self.setpoint_seq,
                "vel_ned_m_s": None if self.vel_ned_m_s is None else [as_f32(v) for v in self.vel_ned_m_s],
                "yaw_deg": None if self.yaw_deg is None else as_f32(self.yaw_deg),
                "yawspeed_deg_s": None if self.yawspeed_deg_s is None else as_f32(self.yawspeed_deg_s),
                "body_frame": self.body_frame,
            }
        )

    @classmethod
    def decode(cls, data: bytes | str) -> FrameAck:
        what = "frame ack"
        o = _json.loads_object(data, what)
        sp = o.get("setpoint_seq")
        vel = _json.opt_vec(o.get("vel_ned_m_s"), "vel_ned_m_s", what, 3)
        yaw = o.get("yaw_deg")
        yr = o.get("yawspeed_deg_s")
        return cls(
            seq=_json.as_int(_json.req(o, "seq", what), "seq", what, lo=0),
            stamp_us=_json.as_int(_json.req(o, "stamp_us", what), "stamp_us", what, lo=0),
            setpoint_seq=None if sp is None else _json.as_int(sp, "setpoint_seq", what, lo=0),
            vel_ned_m_s=vel,  # type: ignore[arg-type]
            yaw_deg=None if yaw is None else _json.as_float(yaw, "yaw_deg", what),
            yawspeed_deg_s=None if yr is None else _json.as_float(yr, "yawspeed_deg_s", what),
            body_frame=bool(o.get("body_frame", False)),
        )

    def matches_setpoint(
        self, vel_m_s: tuple[float, float, float], yaw_rad: float | None, yaw_rate_rad_s: float | None
    ) -> bool:
        """Does a setpoint decoded from SET_POSITION_TARGET_LOCAL_NED (MAVLink units) equal this echo?

        Velocities go on the wire unchanged, so they must agree as float32. Yaw goes through a
        degrees-to-radians conversion inside MAVSDK, so it is compared to 1e-5 rad.
        """
        if self.vel_ned_m_s is None:
            return True
        if any(as_f32(a) != as_f32(b) for a, b in zip(self.vel_ned_m_s, vel_m_s, strict=True)):
            return False
        return _close_rad(self.yaw_deg, yaw_rad) and _close_rad(self.yawspeed_deg_s, yaw_rate_rad_s)


def _close_rad(deg: float | None, rad: float | None) -> bool:
    missing_a = deg is None or math.isnan(deg)
    missing_b = rad is None or math.isnan(rad)
    if missing_a or missing_b:
        return missing_a == missing_b
    return abs(math.radians(deg) - rad) <= 1e-5
