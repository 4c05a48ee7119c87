"""A camera-only Zenoh server: renders frames at the camera rate and publishes them (the I/O edge).

The SITL process publishes its frames itself (with the vehicle's pose); this standalone server is for
testing consumers (``groundstation record``, the companion) and for the latency benchmark. It is a
Zenoh peer listening on one TCP endpoint with multicast scouting off, like the SITL.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import zenoh

from msgs.keys import Keys
from sitl.camera.geometry import euler_to_quat
from sitl.camera.renderer import Camera

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PublishPlan:
    """What to publish: ``frames`` frames at ``rate_hz`` (wall clock) from a pose that descends at
    ``descent_m_s``; ``wall_stamps`` puts the wall clock (us since the epoch) in ``stamp_us`` instead of
    sim time, so a receiver in another process can measure latency. Publishing starts once a subscriber
    matches (or after ``wait_subscriber_s``)."""

    key: str
    frames: int
    rate_hz: float
    start_ned_m: tuple[float, float, float]
    euler_deg: tuple[float, float, float]
    descent_m_s: float = 0.0
    wall_stamps: bool = False
    wait_subscriber_s: float = 10.0


def publish(cam: Camera, session: zenoh.Session, plan: PublishPlan) -> int:
    """Render and publish ``plan.frames`` frames; returns how many were sent."""
    pub = session.declare_publisher(plan.key, express=True)
    q = euler_to_quat(*np.deg2rad(plan.euler_deg))
    period = 1.0 / plan.rate_hz
    sent = 0
    try:
        deadline = time.monotonic() + plan.wait_subscriber_s
        while not pub.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.02)
        t0 = time.monotonic()
        for seq in range(plan.frames):
            t_s = seq * period
            pos = np.array(plan.start_ned_m, dtype=float) + [0.0, 0.0, plan.descent_m_s * t_s]
            pos[2] = min(pos[2], -1.0)
            frame = cam.render(pos, q, [0.0, 0.0, plan.descent_m_s], [0.0, 0.0, 0.0], t_s)
            stamp = time.time_ns() // 1000 if plan.wall_stamps else int(round(t_s * 1e6))
            payload, hdr = cam.encode(frame, seq, stamp)
            pub.put(payload, attachment=hdr.encode())
            sent += 1
            delay = t0 + (seq + 1) * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    finally:
        pub.undeclare()
    log.info("published %d frames on %s", sent, plan.key)
    return sent


def key_for_instance(instance: int) -> str:
    return Keys.for_instance(instance).camera_image
