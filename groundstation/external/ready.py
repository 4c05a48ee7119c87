"""Readiness before arming, retries of temporary refusals, and the ground reference, as a GCS does them.

PX4 refuses to arm for a while after an auto-disarm and while its mission computer link is down
(MAV_RESULT_TEMPORARILY_REJECTED, "Arming denied: Resolve system health failures first"): QGroundControl
waits for the vehicle to say it is ready and lets the pilot try again. Here both are bounded by one
deadline (``ReadinessConfig.timeout_s``): wait until nothing keeps the autopilot from arming, then retry a
temporarily rejected command with a doubling backoff until the deadline; any other refusal, or the
deadline, fails with the autopilot's own words (its STATUSTEXT).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from groundstation.external.config import ReadinessConfig
from groundstation.external.gcs import LANDED_ON_GROUND, CommandRefused, GcsError, GcsLink

log = logging.getLogger(__name__)
T = TypeVar("T")


class NotReady(GcsError):
    """The autopilot did not become ready within the bound; the message lists what was missing."""


@dataclass(frozen=True)
class GroundReference:
    """Where the vehicle stood before take-off, in the autopilot's own local frame (its estimate)."""

    z_m: float  # mean local z at rest on the ground (PX4's estimate drifts: not 0 after a flight)
    pos_ned_m: tuple[float, float, float]
    samples: int
    baro_alt_m: float | None = None  # mean barometric altitude there (ALTITUDE.altitude_monotonic)


def wait_ready(
    link: GcsLink, cfg: ReadinessConfig, deadline: float, stop: threading.Event,
    extra: Callable[[], list[str]] = lambda: [],
) -> None:  # fmt: skip
    """Until ``link.readiness_problems()`` and ``extra()`` are empty, or NotReady at ``deadline``."""
    t0 = time.monotonic()
    problems: list[str] = []
    while time.monotonic() < deadline:
        if stop.is_set():
            raise GcsError("interrupted while waiting for the autopilot to be ready")
        problems = link.readiness_problems(cfg.heartbeat_timeout_s, cfg.position_timeout_s) + extra()
        if not problems:
            log.info("autopilot ready after %.1f s", time.monotonic() - t0)
            return
        time.sleep(0.1)
    texts = link.texts_since(t0 - cfg.statustext_window_s)
    said = f"; autopilot said: {' | '.join(texts[-5:])}" if texts else ""
    raise NotReady(f"not ready to arm after {time.monotonic() - t0:.0f} s: {'; '.join(problems)}{said}")


def with_retry(
    what: str, fn: Callable[[], T], cfg: ReadinessConfig, deadline: float, stop: threading.Event
) -> T:
    """``fn()``, retried with backoff while the autopilot answers TEMPORARILY_REJECTED and the deadline
    allows; the last refusal propagates (with the autopilot's STATUSTEXT)."""
    backoff, tries = cfg.retry_initial_s, 1
    while True:
        try:
            return fn()
        except CommandRefused as exc:
            if not exc.temporary or time.monotonic() + backoff > deadline or stop.is_set():
                if tries > 1:
                    raise CommandRefused(exc.command, exc.result, exc.texts + [f"{tries} tries"]) from None
                raise
            log.info("%s temporarily rejected (%s); retry in %.1f s", what, "; ".join(exc.texts), backoff)
            stop.wait(backoff)
            backoff, tries = min(2 * backoff, cfg.retry_max_s), tries + 1


def ground_reference(
    link: GcsLink, cfg: ReadinessConfig, deadline: float, stop: threading.Event
) -> GroundReference:
    """The local z of the vehicle at rest on the ground (ON_GROUND, slower than ``rest_speed_m_s`` for
    ``rest_s``), averaged over that window: the ground a landing on the same pad comes back to."""
    window: list[tuple[float, float, float]] = []
    baro: list[float] = []
    since: float | None = None
    while time.monotonic() < deadline:
        if stop.is_set():
            raise GcsError("interrupted while reading the ground reference")
        s = link.state()
        now = time.monotonic()
        at_rest = (
            s is not None
            and s.landed_state == LANDED_ON_GROUND
            and float(np.linalg.norm(s.vel_ned_m_s)) <= cfg.rest_speed_m_s
        )
        if not at_rest:
            window.clear()
            baro.clear()
            since = None
        else:
            since = now if since is None else since
            window.append(s.pos_ned_m)
            if s.baro_alt_m is not None and (not baro or baro[-1] != s.baro_alt_m):
                baro.append(s.baro_alt_m)  # distinct samples (ALTITUDE comes at a few Hz)
            if now - since >= cfg.rest_s and len(window) >= 3:
                p = np.mean(np.array(window), axis=0)
                b = float(np.mean(baro)) if baro else None
                return GroundReference(float(p[2]), tuple(float(x) for x in p), len(window), b)
        time.sleep(0.05)
    raise NotReady("the vehicle never came to rest on the ground (landed state ON_GROUND, at rest)")


def baro_at_rest(link: GcsLink, duration_s: float, stop: threading.Event) -> float | None:
    """Mean barometric altitude over ``duration_s`` (the vehicle standing disarmed), None without one."""
    vals: list[float] = []
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline and not stop.is_set():
        s = link.state()
        if s is not None and s.baro_alt_m is not None and (not vals or vals[-1] != s.baro_alt_m):
            vals.append(s.baro_alt_m)
        time.sleep(0.05)
    return float(np.mean(vals)) if vals else None
