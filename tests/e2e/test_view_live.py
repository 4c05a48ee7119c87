"""``python -m groundstation view --live`` against a real hovering SITL: a Foxglove WebSocket client (the
protocol by hand: HTTP upgrade with subprotocol ``foxglove.sdk.v1``, JSON ``advertise``, ``subscribe``,
binary message data) sees every recording channel advertised with its schema, and camera frames arrive
stamped on the SITL's clock (compared with ``sim/truth``)."""

from __future__ import annotations

import base64
import json
import os
import re
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.sitl_harness import SimLink, SitlProcessHandle

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
TOPICS = {"/camera/image", "/camera/calibration", "/camera/frame", "/camera/detections", "/camera/pad_truth", "/tf",
          "/scene", "/sim/truth", "/companion/status"}  # fmt: skip


class WsClient:
    """The smallest WebSocket client the test needs (RFC 6455: masked client frames, no fragmentation)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
            "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n".encode()
        )
        buf = b""
        while b"\r\n\r\n" not in buf:
            buf += self.sock.recv(4096)
        head, self.buf = buf.split(b"\r\n\r\n", 1)
        assert head.startswith(b"HTTP/1.1 101"), head

    def _read(self, n: int) -> bytes:
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 16)
            if not chunk:
                raise ConnectionError("server closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self) -> tuple[int, bytes]:
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._read(8))[0]
        return b0 & 0x0F, self._read(n)

    def send_json(self, obj: dict) -> None:
        data, mask = json.dumps(obj).encode(), os.urandom(4)
        hdr = bytes([0x81]) + (
            bytes([0x80 | len(data)]) if len(data) < 126 else struct.pack(">BH", 0x80 | 126, len(data))
        )
        self.sock.sendall(hdr + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(data)))

    def close(self) -> None:
        self.sock.close()


def test_live_view_serves_every_channel_and_camera_frames_on_the_sim_clock():
    with SitlProcessHandle("--start-ned", "0", "0", "-20") as sitl:
        sim = SimLink(sitl.ports.zenoh_endpoint)
        view = subprocess.Popen(
            [sys.executable, "-m", "groundstation", "view", "--live", "--zenoh-connect", sitl.ports.zenoh_endpoint,
             "--port", "0", "--duration-s", "60"],
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            line = view.stdout.readline()
            port = int(re.search(r"ws://127\.0\.0\.1:(\d+)", line).group(1))
            ws = WsClient(port)
            channels: dict[str, dict] = {}
            deadline = time.monotonic() + 20
            while set(channels) < TOPICS and time.monotonic() < deadline:
                op, data = ws.recv()
                if op == 1 and (msg := json.loads(data)).get("op") == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            assert set(channels) == TOPICS
            assert channels["/camera/image"]["schemaName"] == "foxglove.CompressedImage"
            assert channels["/camera/detections"]["schemaName"] == "foxglove.ImageAnnotations"
            assert channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
            ws.send_json(
                {
                    "op": "subscribe",
                    "subscriptions": [{"id": 7, "channelId": channels["/camera/image"]["id"]}],
                }
            )
            stamps_ns = []
            while len(stamps_ns) < 5 and time.monotonic() < deadline + 20:
                op, data = ws.recv()
                if op == 2 and data[0] == 0x01:  # message data: sub id (u32), log time (u64 ns), payload
                    sub_id, t_ns = struct.unpack_from("<IQ", data, 1)
                    assert sub_id == 7 and len(data) > 1000  # a JPEG frame
                    stamps_ns.append(t_ns)
            truth_s = sim.latest().t_s
            assert len(stamps_ns) == 5 and stamps_ns == sorted(stamps_ns)
            assert abs(stamps_ns[-1] * 1e-9 - truth_s) < 2.0  # the SITL's clock, not the wall clock
            gaps = [(b - a) / 1e8 for a, b in zip(stamps_ns, stamps_ns[1:], strict=False)]
            assert all(g >= 0.99 and abs(g - round(g)) < 0.01 for g in gaps), gaps  # on the 10 Hz frame grid
            ws.close()
        finally:
            view.terminate()
            view.wait(timeout=10)
            sim.close()
