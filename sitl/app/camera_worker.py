"""Renders, encodes and publishes camera frames off the sim loop, so the 200 Hz physics never waits for
the renderer in realtime (a frame due while the previous one is still rendering is dropped and counted).
The worker thread hands each pose to the renderer child process (``render_process``) and publishes the
answer. In lockstep the sim loop waits for each frame (``submit(..., wait=True)``)."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from msgs.profiling import StageClock, name_os_thread

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrameJob:
    seq: int
    t_s: float  # sim time: the frame's stamp
    scene_t_s: float  # time since the last reset: seeds the sensor noise and weather, so a trial's frames
    # do not depend on how long the process ran before it
    pos_ned_m: np.ndarray
    quat_wxyz: np.ndarray
    vel_ned_m_s: np.ndarray
    omega_body_rad_s: np.ndarray


@dataclass(frozen=True)
class FrameInfo:
    """What the truth needs of the newest published frame."""

    seq: int
    t_s: float
    pad_box_px: tuple[float, float, float, float] | None


class CameraWorker:
    def __init__(self, renderer, publish: Callable[[bytes, bytes], None]) -> None:
        self.renderer = renderer  # RenderProcess (or anything with render_encode/set_condition/close)
        self._publish = publish
        self._cond = threading.Condition()
        self._job: FrameJob | None = None
        self._busy = False
        self._stop = False
        self.latest: FrameInfo | None = None
        self.published = 0
        self.dropped = 0
        self.errors = 0
        self.stages = StageClock()  # this thread's CPU: receiving the renderer's answer, publishing it
        self._thread = threading.Thread(target=self._run, name="camera-worker", daemon=True)
        self._thread.start()

    def submit(self, job: FrameJob, wait: bool, timeout_s: float = 30.0) -> bool:
        """Queue a frame; False (dropped) when the worker is still busy and ``wait`` is False."""
        with self._cond:
            if self._busy and not wait:
                self.dropped += 1
                return False
            if not self._cond.wait_for(lambda: not self._busy, timeout=timeout_s):
                self.dropped += 1
                return False
            self._job, self._busy = job, True
            self._cond.notify_all()
            if wait:
                return self._cond.wait_for(lambda: not self._busy, timeout=timeout_s)
            return True

    def set_condition(self, name: str, seed: int) -> None:
        with self._cond:
            self._cond.wait_for(lambda: not self._busy, timeout=30.0)
            self.renderer.set_condition(name, seed)

    def _run(self) -> None:
        name_os_thread("sitl-cam-relay")
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._job is not None or self._stop)
                if self._stop:
                    return
                job = self._job
                self._job = None
            try:
                self._render(job)
            except Exception:  # a renderer failure must not kill the simulator; it is logged and counted
                self.errors += 1
                log.exception("camera frame %d failed", job.seq)
            with self._cond:
                self._busy = False
                self._cond.notify_all()

    def renderer_stages(self) -> dict[str, dict[str, float]]:
        """The renderer child's own stage CPU (empty if it cannot tell: no answer, or gone)."""
        with self._cond:
            self._cond.wait_for(lambda: not self._busy, timeout=5.0)
            get = getattr(self.renderer, "stages", None)
            try:
                return get() if get is not None else {}
            except (OSError, EOFError, ValueError):
                return {}

    def _render(self, job: FrameJob) -> None:
        t0 = time.thread_time_ns()
        payload, header_json, pad_box = self.renderer.render_encode(
            job.seq,
            job.t_s,
            job.scene_t_s,
            job.pos_ned_m,
            job.quat_wxyz,
            job.vel_ned_m_s,
            job.omega_body_rad_s,
        )
        t1 = time.thread_time_ns()
        self._publish(payload, header_json)
        self.stages.add("receive", t1 - t0)
        self.stages.add("publish", time.thread_time_ns() - t1)
        box = None if pad_box is None else tuple(float(x) for x in pad_box)
        self.latest = FrameInfo(job.seq, job.t_s, box)
        self.published += 1

    def close(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(timeout=5.0)
        self.renderer.close()
