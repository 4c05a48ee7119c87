"""Conversions at the vehicle edge: autopilot ControlTarget -> vehicle Reference, Observation -> views."""

from __future__ import annotations

import numpy as np

from sitl.autopilot import Autopilot, ControlTarget, VehicleView
from sitl.mavlink.telemetry import Snapshot
from sitl.vehicle import Observation, Reference


def to_reference(t: ControlTarget) -> Reference:
    """Numpy float32 leaves, which the jitted ``advance`` takes as they are (``Reference.make`` builds
    JAX arrays: seven dispatches, most of a tick's cost at 200 Hz)."""
    f = lambda v: np.asarray(v, dtype=np.float32)  # noqa: E731
    return Reference(
        f(t.vel_ned_m_s),
        f(t.pos_ned_m),
        f(t.pos_hold),
        f(t.yaw_rad),
        f(t.yaw_rate_rad_s),
        f(t.yaw_hold),
        f(t.motors_on),
    )


def to_view(obs: Observation, t_s: float) -> VehicleView:
    """The autopilot's view at the process clock ``t_s`` (monotonic across resets, unlike the step count)."""
    return VehicleView(
        t_s=t_s,
        pos_ned_m=obs.pos_ned_m,
        vel_ned_m_s=obs.vel_ned_m_s,
        yaw_rad=float(obs.euler_rad[2]),
        omega_body_rad_s=obs.omega_body_rad_s,
        on_ground=obs.on_ground,
        height_agl_m=obs.height_agl_m,
    )


def to_snapshot(obs: Observation, t_s: float, ap: Autopilot) -> Snapshot:
    return Snapshot(
        t_s=t_s,
        pos_ned_m=obs.pos_ned_m,
        vel_ned_m_s=obs.vel_ned_m_s,
        quat_wxyz=obs.quat_wxyz,
        euler_rad=obs.euler_rad,
        omega_body_rad_s=obs.omega_body_rad_s,
        height_agl_m=max(obs.height_agl_m, 0.0),
        armed=ap.armed,
        mode=ap.mode,
        landed_state=ap.landed_state(),
    )
