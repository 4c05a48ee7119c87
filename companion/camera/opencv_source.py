"""Camera source: anything OpenCV's ``VideoCapture`` opens (device index, video file, RTSP/HTTP stream).

A reader thread grabs frames as fast as the source gives them (a file is paced to its own frame rate,
as a live camera would be) and keeps only the newest. Intrinsics come from the config: ``fx_px`` or,
when unset, the horizontal field of view. Simplification: a plain camera has no autopilot clock, so
frames are stamped with this computer's monotonic clock and the pipeline uses the newest telemetry
instead of waiting for telemetry at the stamp (``stamps_on_autopilot_clock = False``).
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time

import cv2
import numpy as np

from companion.camera.frames import DecodedFrame, FrameStats, LatestSlot
from companion.config import CameraConfig
from companion.control.geometry import Intrinsics

log = logging.getLogger(__name__)


def intrinsics_from_config(cfg: CameraConfig, width_px: int, height_px: int) -> Intrinsics:
    fx = cfg.fx_px if cfg.fx_px > 0 else (width_px / 2.0) / math.tan(math.radians(cfg.fov_deg) / 2.0)
    fy = cfg.fy_px if cfg.fy_px > 0 else fx
    cx = cfg.cx_px if cfg.cx_px >= 0 else width_px / 2.0
    cy = cfg.cy_px if cfg.cy_px >= 0 else height_px / 2.0
    return Intrinsics(fx, fy, cx, cy, width_px, height_px)


def parse_source(spec: str) -> int | str:
    """'opencv:0' -> device 0; 'opencv:video.mp4' / 'opencv:rtsp://...' -> that string."""
    src = spec.removeprefix("opencv:")
    return int(src) if src.isdigit() else src


class OpenCvCameraSource:
    stamps_on_autopilot_clock = False

    def __init__(self, source: int | str, cfg: CameraConfig):
        self._source = source
        self._cfg = cfg
        self.stats = FrameStats()
        self._slot: LatestSlot | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._cap: cv2.VideoCapture | None = None
        self.ended = threading.Event()  # the source ran out (end of file, device gone)

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self._cap = cv2.VideoCapture(self._source)
        if not self._cap.isOpened():
            raise RuntimeError(f"camera: OpenCV cannot open source {self._source!r}")
        self._slot = LatestSlot(loop, self.stats)
        self._thread = threading.Thread(target=self._read_loop, name="opencv-camera", daemon=True)
        self._thread.start()
        log.info("camera: reading OpenCV source %r", self._source)

    def _read_loop(self) -> None:
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        is_file = isinstance(self._source, str) and "://" not in self._source
        period_s = 1.0 / fps if is_file and fps and fps > 0 else 0.0
        t0, seq = time.monotonic(), 0
        while not self._stop.is_set():
            ok, img = self._cap.read()
            if not ok or img is None:
                log.info("camera: OpenCV source %r ended after %d frames", self._source, seq)
                self.ended.set()
                return
            self.stats.count_received()
            if img.dtype != np.uint8 or img.ndim not in (2, 3):
                self.stats.count_drop("bad_image")
                continue
            if img.ndim == 2:
                img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
            now = time.monotonic()
            k = intrinsics_from_config(self._cfg, img.shape[1], img.shape[0])
            self._slot.put(DecodedFrame(seq, int((now - t0) * 1e6), img, k, now))
            seq += 1
            if period_s > 0:
                self._stop.wait(max(0.0, t0 + seq * period_s - time.monotonic()))

    async def next_frame(self, timeout_s: float) -> DecodedFrame | None:
        return await self._slot.take(timeout_s)  # type: ignore[return-value]

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._cap is not None:
            self._cap.release()
