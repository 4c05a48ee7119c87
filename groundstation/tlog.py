"""The ground station's MAVLink link (UDP, the autopilot sends to 14550+N), recorded as ``.tlog``.

A ``.tlog`` is the format QGroundControl and MAVProxy write: each message as an 8-byte big-endian
microsecond wall-clock timestamp followed by the raw MAVLink packet; ``pymavlink.mavutil.mavlink_connection``
opens it. The link sends a GCS HEARTBEAT at 1 Hz (sysid 255, compid 190, as QGroundControl does) and
records both what it receives and its own heartbeats. ``rotate(path)`` switches the file between
trials without dropping the link.

A campaign's GCS link only records, so it frames packets (v1/v2 header, length, signature, CRC with
the message's CRC_EXTRA) and never decodes fields: a bad packet is dropped and counted, a good one is
written as it came. That is a fifth of what a full pymavlink parse costs per message.
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import struct
import threading
import time
from pathlib import Path
from typing import BinaryIO

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from msgs.profiling import name_os_thread  # noqa: E402

log = logging.getLogger(__name__)

GCS_SYSID = 255
GCS_COMPID = 190  # MAV_COMP_ID_MISSIONPLANNER, what ground stations use
HEARTBEAT_PERIOD_S = 1.0


MAV1_STX, MAV2_STX = 0xFE, 0xFD
MAV2_SIGNED = 0x01  # incompat_flags bit: a 13-byte signature follows the CRC


def split_packets(datagram: bytes) -> tuple[list[tuple[int, bytes]], int]:
    """The MAVLink packets of one UDP datagram as (msgid, bytes), and how many bad ones were dropped.

    A packet whose header, length or CRC does not check out ends the datagram (its framing is lost)."""
    out: list[tuple[int, bytes]] = []
    i, n = 0, len(datagram)
    while i < n:
        stx = datagram[i]
        if stx == MAV2_STX and i + 10 <= n:
            plen, flags = datagram[i + 1], datagram[i + 2]
            msgid = datagram[i + 7] | datagram[i + 8] << 8 | datagram[i + 9] << 16
            end = i + 10 + plen + 2
            total = end + (13 if flags & MAV2_SIGNED else 0)
        elif stx == MAV1_STX and i + 6 <= n:
            plen, msgid = datagram[i + 1], datagram[i + 5]
            end = i + 6 + plen + 2
            total = end
        else:
            return out, 1
        info = mavlink2.mavlink_map.get(msgid)
        if total > n or info is None:
            return out, 1
        crc = mavlink2.x25crc(datagram[i + 1 : end - 2])
        crc.accumulate(struct.pack("B", info.crc_extra))
        if crc.crc != struct.unpack_from("<H", datagram, end - 2)[0]:
            return out, 1
        out.append((msgid, datagram[i:total]))
        i = total
    return out, 0


class GcsLink:
    """Listen on ``127.0.0.1:port`` for the autopilot, record to a .tlog, send heartbeats; a thread.

    ``port=0`` binds a free port chosen by the OS (read it from ``.port``): no window in which another
    process can take a port that was only reported free. ``counts`` holds packets per message name
    (``BAD_DATA`` for dropped ones)."""

    def __init__(self, port: int, tlog_path: str | Path | None = None):
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(("127.0.0.1", port))
        except OSError:
            self._sock.close()
            raise
        self._sock.settimeout(0.2)
        self.port = int(self._sock.getsockname()[1])
        self._mav = mavlink2.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self._peer: tuple[str, int] | None = None  # the autopilot, once heard (answers go there)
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

    def _record(self, packets: list[bytes]) -> None:
        with self._lock:
            if self._file is not None:
                stamp = struct.pack(">Q", int(time.time() * 1e6))
                self._file.write(b"".join(stamp + p for p in packets))

    def _send_heartbeat(self) -> None:
        msg = self._mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        buf = msg.pack(self._mav)
        if self._peer is not None:  # the autopilot has been heard: answer the address it sends from
            self._sock.sendto(buf, self._peer)
            self._record([buf])

    def _run(self) -> None:
        name_os_thread("gs-tlog")
        next_hb = time.monotonic()
        while not self._stop.is_set():
            try:
                data, addr = self._sock.recvfrom(65535)
            except TimeoutError:
                data = b""
            except OSError as exc:
                if self._stop.is_set():
                    break
                log.warning("gcs link %d: %s", self.port, exc)
                continue
            if data:
                self._peer = addr
                packets, bad = split_packets(data)
                if bad:
                    self.counts["BAD_DATA"] = self.counts.get("BAD_DATA", 0) + bad
                for msgid, _ in packets:
                    name = mavlink2.mavlink_map[msgid].msgname
                    self.counts[name] = self.counts.get(name, 0) + 1
                    if msgid == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
                        self.last_heartbeat_wall_s = time.monotonic()
                if packets:
                    self._record([p for _, p in packets])
            if time.monotonic() >= next_hb:
                next_hb += HEARTBEAT_PERIOD_S
                with contextlib.suppress(OSError):
                    self._send_heartbeat()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.rotate(None)
        with contextlib.suppress(OSError):
            self._sock.close()
