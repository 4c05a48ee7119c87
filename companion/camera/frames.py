"""Frames as the companion sees them, the drop counters, the payload decoder and the newest-frame slot.

Every source hands the pipeline ``DecodedFrame``s through a ``LatestSlot``: a producer thread (Zenoh's
callback thread, an OpenCV reader thread) overwrites the slot, so a slow consumer always gets the
newest frame and never a queue of old ones; overwritten frames count as ``superseded``.
"""

from __future__ import annotations

import asyncio
import threading
from collections import Counter
from dataclasses import dataclass, field

import cv2
import numpy as np

from companion.control.geometry import Intrinsics
from msgs import CameraHeader, MessageError


@dataclass(frozen=True)
class DecodedFrame:
    seq: int
    stamp_us: int  # capture time; on the autopilot's clock when the source says so
    image_bgr: np.ndarray  # uint8 HxWx3
    intrinsics: Intrinsics
    received_monotonic_s: float  # when it arrived here (time.monotonic), for latency figures


@dataclass
class FrameStats:
    """Thread-safe counters: frames received, and drops by reason (``invalid_header``, ``oversized``...)."""

    received: int = 0
    superseded: int = 0
    dropped_by_reason: Counter = field(default_factory=Counter)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def count_received(self) -> None:
        with self._lock:
            self.received += 1

    def count_drop(self, reason: str) -> None:
        with self._lock:
            self.dropped_by_reason[reason] += 1

    def count_superseded(self) -> None:
        with self._lock:
            self.superseded += 1

    @property
    def dropped(self) -> int:
        """Frames never acted on: invalid ones plus those overwritten by a newer frame."""
        with self._lock:
            return sum(self.dropped_by_reason.values()) + self.superseded


def decode_payload(header: CameraHeader, payload: bytes) -> np.ndarray:
    """Image bytes -> BGR uint8 array of the header's size; MessageError naming what is wrong."""
    w, h = header.width, header.height
    if header.encoding in ("bgr8", "mono8"):
        ch = 3 if header.encoding == "bgr8" else 1
        if len(payload) != w * h * ch:
            raise MessageError(
                f"camera frame {header.seq}: {header.encoding} payload of {len(payload)} bytes, expected {w * h * ch}"
            )
        img = np.frombuffer(payload, dtype=np.uint8).reshape(h, w, ch)
        return img.copy() if ch == 3 else cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    img = cv2.imdecode(np.frombuffer(payload, dtype=np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise MessageError(
            f"camera frame {header.seq}: {header.encoding} payload does not decode (corrupt or truncated)"
        )
    if img.shape[:2] != (h, w):
        raise MessageError(
            f"camera frame {header.seq}: decoded {img.shape[1]}x{img.shape[0]}, header says {w}x{h}"
        )
    return img


class LatestSlot:
    """One-element mailbox from a producer thread to an asyncio consumer; newest wins."""

    def __init__(self, loop: asyncio.AbstractEventLoop, stats: FrameStats):
        self._loop = loop
        self._stats = stats
        self._lock = threading.Lock()
        self._item: object | None = None
        self._event = asyncio.Event()

    def put(self, item: object) -> None:
        """Called from any thread."""
        with self._lock:
            if self._item is not None:
                self._stats.count_superseded()
            self._item = item
        self._loop.call_soon_threadsafe(self._event.set)

    async def take(self, timeout_s: float) -> object | None:
        """The newest item, waiting up to ``timeout_s``; None on timeout."""
        deadline = self._loop.time() + timeout_s
        while True:
            with self._lock:
                item, self._item = self._item, None
                if item is not None:
                    return item
                self._event.clear()
            remaining = deadline - self._loop.time()
            if remaining <= 0:
                return None
            try:
                await asyncio.wait_for(self._event.wait(), remaining)
            except TimeoutError:
                return None
