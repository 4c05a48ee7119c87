"""One MAVLink 2 UDP link: a socket, a fixed peer address, a parser, optional signing, counters.

Like PX4 SITL, the autopilot binds its own local port and *sends to* a fixed peer port (14540+N for the
offboard API, 14550+N for the ground station); the peer (MAVSDK ``udpin://``) answers to the source
address. Sends are serialised by a lock because the sim loop (telemetry), the heartbeat thread and the
receive thread (acks) all send. Malformed input never raises out of ``receive``: it is counted.
"""

from __future__ import annotations

import contextlib
import logging
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

log = logging.getLogger(__name__)

MAX_DATAGRAM_BYTES = 65535
SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01, the MAVLink signing timestamp epoch (10 us units)


class LinkError(RuntimeError):
    """A link that cannot be opened (port in use, bad key file); the message names the link and port."""


class _Sink:
    """File-like target of pymavlink's ``send``: one datagram per packed message."""

    def __init__(self, sock: socket.socket, peer: tuple[str, int]) -> None:
        self.sock, self.peer = sock, peer

    def write(self, buf: bytes) -> None:
        # nobody listening yet (ICMP port unreachable): UDP links are fire-and-forget
        with contextlib.suppress(OSError):
            self.sock.sendto(buf, self.peer)


def read_signing_key(path: str | Path) -> bytes:
    """A 32-byte signing key from a file: 64 hex characters, or any text (hashed with SHA-256)."""
    import hashlib

    p = Path(path)
    if not p.is_file():
        raise LinkError(f"signing key file not found: {p}")
    text = p.read_text().strip()
    try:
        key = bytes.fromhex(text)
        if len(key) == 32:
            return key
    except ValueError:
        pass
    return hashlib.sha256(text.encode()).digest()


class MavLink:
    def __init__(
        self,
        name: str,
        sysid: int,
        compid: int,
        bind: tuple[str, int],
        peer: tuple[str, int],
        signing_key: bytes | None = None,
    ) -> None:
        self.name = name
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(bind)
        except OSError as exc:
            self.sock.close()
            raise LinkError(
                f"MAVLink {name} link: cannot bind {bind[0]}:{bind[1]} ({exc.strerror})"
            ) from None
        self.sock.setblocking(False)
        self.peer = peer
        self.mav = mavlink2.MAVLink(_Sink(self.sock, peer), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self._send_lock = threading.Lock()
        self.sent: Counter[str] = Counter()
        self.stats: Counter[str] = Counter()
        self.signing = signing_key is not None
        if signing_key is not None:
            self.mav.signing.secret_key = signing_key
            self.mav.signing.link_id = 1
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - SIGNING_EPOCH_UNIX_S) * 1e5)
            self.mav.signing.allow_unsigned_callback = self._allow_unsigned

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    @staticmethod
    def _allow_unsigned(_mav: mavlink2.MAVLink, msg_id: int) -> bool:
        # Heartbeats and RADIO_STATUS are allowed unsigned (as in ArduPilot/PX4), everything else is refused.
        return msg_id in (mavlink2.MAVLINK_MSG_ID_HEARTBEAT, mavlink2.MAVLINK_MSG_ID_RADIO_STATUS)

    def send(self, msg: mavlink2.MAVLink_message) -> None:
        with self._send_lock:
            self.mav.send(msg)
        self.sent[msg.get_type()] += 1

    def receive(self, on_message: Callable[[mavlink2.MAVLink_message], None]) -> int:
        """Drain the socket; call ``on_message`` for each valid message. Returns datagrams read."""
        n = 0
        while True:
            try:
                data, _addr = self.sock.recvfrom(MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                return n
            except OSError:
                self.stats["socket_errors"] += 1
                return n
            n += 1
            self.stats["datagrams"] += 1
            for msg in self._parse(data):
                on_message(msg)

    def _parse(self, data: bytes) -> list[mavlink2.MAVLink_message]:
        rejected_before = self.mav.signing.reject_count
        try:
            msgs = self.mav.parse_buffer(data) or []
        except Exception:  # pymavlink raises MAVError and, on odd input, struct/index errors
            self.stats["malformed"] += 1
            self._reset_parser()
            return []
        good = []
        for m in msgs:
            if isinstance(m, mavlink2.MAVLink_bad_data):
                if "signature" in str(getattr(m, "reason", "")).lower():
                    self.stats["signature_rejected"] += 1
                else:
                    self.stats["malformed"] += 1
            elif isinstance(m, mavlink2.MAVLink_unknown):
                self.stats["unknown_msg"] += 1
            else:
                good.append(m)
        if self.mav.signing.reject_count > rejected_before and not any(
            isinstance(m, mavlink2.MAVLink_bad_data) for m in msgs
        ):
            self.stats["signature_rejected"] += self.mav.signing.reject_count - rejected_before
        # one datagram carries whole frames: a partial frame left in the buffer is garbage, drop it
        if self.mav.buf_len() > 0:
            self.stats["truncated"] += 1
        self._reset_parser()
        return good

    def _reset_parser(self) -> None:
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        self.mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
        self.mav.have_prefix_error = False

    def close(self) -> None:
        self.sock.close()
