"""The ground station's MAVLink link (UDP, the autopilot sends to 14550+N), recorded as ``.tlog``.

A ``.tlog`` is the format QGroundControl and MAVProxy write: each message as an 8-byte big-endian
microsecond wall-clock timestamp followed by the raw MAVLink packet; ``pymavlink.mavutil.mavlink_connection``
opens it. The link sends a GCS HEARTBEAT at 1 Hz (sysid 255, compid 190, as QGroundControl does) and
records both what it receives and its own heartbeats. ``rotate(path)`` switches the file between
trials without dropping the link.
"""

from __future__ import annotations

import contextlib
import logging
import os
import struct
import threading
import time
from pathlib import Path
from typing import BinaryIO

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from msgs.profiling import name_os_thread  # noqa: E402

log = logging.getLogger(__name__)

GCS_SYSID = 255
GCS_COMPID = 190  # MAV_COMP_ID_MISSIONPLANNER, what ground stations use
HEARTBEAT_PERIOD_S = 1.0


class GcsLink:
    """Listen on ``127.0.0.1:port`` for the autopilot, record to a .tlog, send heartbeats; a thread.

    ``port=0`` binds a free port chosen by the OS (read it from ``.port``): no window in which another
    process can take a port that was only reported free."""

    def __init__(self, port: int, tlog_path: str | Path | None = None):
        self._conn = mavutil.mavlink_connection(
            f"udpin:127.0.0.1:{port}", source_system=GCS_SYSID, source_component=GCS_COMPID
        )
        self.port = int(self._conn.port.getsockname()[1])
        self._lock = threading.Lock()
        self._file: BinaryIO | None = None
        self._stop = threading.Event()
        self.counts: dict[str, int] = {}
        self.last_heartbeat_wall_s: float | None = None
        if tlog_path is not None:
            self.rotate(tlog_path)
        self._thread = threading.Thread(target=self._run, name=f"gcs-{port}", daemon=True)
        self._thread.start()

    def rotate(self, tlog_path: str | Path | None) -> None:
        """Close the current .tlog and record into ``tlog_path`` from now on (None: stop recording)."""
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None
            if tlog_path is not None:
                Path(tlog_path).parent.mkdir(parents=True, exist_ok=True)
                self._file = open(tlog_path, "wb")  # noqa: SIM115 - closed by rotate/close

    def _record(self, buf: bytes) -> None:
        with self._lock:
            if self._file is not None:
                self._file.write(struct.pack(">Q", int(time.time() * 1e6)) + buf)

    def _send_heartbeat(self) -> None:
        m = self._conn.mav
        msg = m.heartbeat_encode(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        buf = msg.pack(m)
        if self._conn.clients:  # the autopilot has been heard: udpin answers the addresses it heard from
            self._conn.write(buf)
            self._record(buf)

    def _run(self) -> None:
        name_os_thread("gs-tlog")
        next_hb = time.monotonic()
        while not self._stop.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError) as exc:
                if self._stop.is_set():
                    break
                log.warning("gcs link %d: %s", self.port, exc)
                continue
            if msg is not None and msg.get_type() != "BAD_DATA":
                name = msg.get_type()
                self.counts[name] = self.counts.get(name, 0) + 1
                if name == "HEARTBEAT":
                    self.last_heartbeat_wall_s = time.monotonic()
                self._record(msg.get_msgbuf())
            if time.monotonic() >= next_hb:
                next_hb += HEARTBEAT_PERIOD_S
                with contextlib.suppress(OSError):
                    self._send_heartbeat()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.rotate(None)
        with contextlib.suppress(OSError):
            self._conn.close()
