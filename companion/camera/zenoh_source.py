"""Camera source: the Zenoh camera contract (``vtol/{id}/camera/down/image``, see msgs/camera.py).

The subscriber callback (Zenoh's thread) only checks the header and the payload size and puts the raw
frame in the newest-frame slot; decoding runs in a worker thread when the pipeline asks for a frame, so
neither Zenoh's thread nor the event loop ever decodes JPEG. Bad headers, oversized, empty, corrupt or
truncated payloads are dropped and counted by reason.
"""

from __future__ import annotations

import asyncio
import logging
import time
from concurrent.futures import Executor

import zenoh

from companion.camera.frames import DecodedFrame, FrameStats, LatestSlot, decode_payload
from companion.control.geometry import Intrinsics
from msgs import CameraFrame, MessageError
from msgs.profiling import StageClock

log = logging.getLogger(__name__)


class ZenohCameraSource:
    stamps_on_autopilot_clock = True  # the contract's stamp_us is autopilot time since boot

    def __init__(self, session: zenoh.Session, key: str, max_payload_bytes: int, executor: Executor):
        self._session = session
        self._key = key
        self._max_payload = max_payload_bytes
        self._executor = executor
        self.stats = FrameStats()
        self.stages = StageClock()
        self._slot: LatestSlot | None = None
        self._sub = None

    def start(self, loop: asyncio.AbstractEventLoop) -> None:
        self._slot = LatestSlot(loop, self.stats)
        self._sub = self._session.declare_subscriber(self._key, self._on_sample)
        log.info("camera: subscribed to %s", self._key)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        now = time.monotonic()
        self.stats.count_received()
        payload = sample.payload.to_bytes()
        if len(payload) > self._max_payload:
            self.stats.count_drop("oversized")
            log.warning("camera: dropped a %d-byte payload (limit %d)", len(payload), self._max_payload)
            return
        try:
            att = None if sample.attachment is None else sample.attachment.to_bytes()
            frame = CameraFrame.from_wire(payload, att)
        except MessageError as exc:
            self.stats.count_drop("invalid_header")
            log.warning("camera: dropped a frame: %s", exc)
            return
        self._slot.put((frame, now))

    def _decode(self, frame: CameraFrame):
        """Worker thread: the payload to BGR, its thread CPU counted as the ``decode`` stage."""
        with self.stages.stage("decode"):
            return decode_payload(frame.header, frame.payload)

    async def next_frame(self, timeout_s: float) -> DecodedFrame | None:
        """The newest valid frame, decoded off the loop; None when none arrives within ``timeout_s``."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while (remaining := deadline - loop.time()) > 0:
            item = await self._slot.take(remaining)
            if item is None:
                return None
            frame, received = item
            try:
                image = await loop.run_in_executor(self._executor, self._decode, frame)
            except MessageError as exc:
                self.stats.count_drop("undecodable")
                log.warning("camera: dropped a frame: %s", exc)
                continue
            h = frame.header
            return DecodedFrame(
                seq=h.seq,
                stamp_us=h.stamp_us,
                image_bgr=image,
                intrinsics=Intrinsics(h.fx, h.fy, h.cx, h.cy, h.width, h.height),
                received_monotonic_s=received,
            )
        return None

    def close(self) -> None:
        if self._sub is not None:
            self._sub.undeclare()
            self._sub = None
