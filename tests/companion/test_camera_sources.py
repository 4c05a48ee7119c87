import asyncio
import json
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pytest

from companion.camera import OpenCvCameraSource, ZenohCameraSource, parse_source
from companion.config import CameraConfig
from msgs import CameraHeader
from msgs.zenoh_session import connect_peer, open_peer

KEY = "vtol/1/camera/down/image"


def jpeg(w=64, h=48, value=120):
    img = np.full((h, w, 3), value, np.uint8)
    cv2.rectangle(img, (10, 10), (30, 30), (255, 255, 255), -1)
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    return buf.tobytes()


def header(seq, w=64, h=48, encoding="jpeg"):
    return CameraHeader(seq, 1000 * seq, w, h, encoding, 50.0, 50.0, w / 2, h / 2).encode()


@pytest.fixture
def link(tcp_port):
    endpoint = f"tcp/127.0.0.1:{tcp_port}"
    pub = open_peer(listen=[endpoint])
    sub = connect_peer(endpoint)
    executor = ThreadPoolExecutor(1)
    try:
        yield pub, sub, executor
    finally:
        sub.close()
        pub.close()
        executor.shutdown()


async def wait_connected(pub, source, timeout_s=5.0):
    """Publish a probe until the subscriber sees it (the peers connect in the background)."""
    for _ in range(int(timeout_s / 0.05)):
        pub.put(KEY, jpeg(), attachment=header(0))
        frame = await source.next_frame(0.05)
        if frame is not None:
            return frame
    raise AssertionError("subscriber never connected")


def test_zenoh_source_decodes_and_drops_bad_frames(link):
    pub, sub, executor = link

    async def run():
        src = ZenohCameraSource(sub, KEY, max_payload_bytes=20_000, executor=executor)
        src.start(asyncio.get_running_loop())
        await wait_connected(pub, src)
        base_received = src.stats.received
        good = jpeg()
        bad = [
            (good, None),  # no header
            (good, b"not json"),
            (good, json.dumps({"seq": 1}).encode()),  # missing fields
            (good, header(1, encoding="h264")),  # unknown encoding
            (good[: len(good) // 2], header(2)),  # truncated JPEG
            (b"\x00" * 500, header(3)),  # corrupt
            (b"\xff" * 30_000, header(4)),  # oversized
            (good, header(5, w=100, h=48)),  # size disagrees with the header
            (b"\x01" * 10, header(6, encoding="bgr8")),  # raw payload of the wrong length
        ]
        for payload, att in bad:
            pub.put(KEY, payload, attachment=att)
            await asyncio.sleep(0.02)
            assert await src.next_frame(0.15) is None
        raw = np.arange(64 * 48 * 3, dtype=np.uint8).reshape(48, 64, 3)
        pub.put(KEY, raw.tobytes(), attachment=header(7, encoding="bgr8"))
        frame = await src.next_frame(2.0)
        src.close()
        return src.stats, base_received, frame, raw

    stats, base, frame, raw = asyncio.run(run())
    assert frame.seq == 7 and frame.stamp_us == 7000
    np.testing.assert_array_equal(frame.image_bgr, raw)
    assert (frame.intrinsics.fx, frame.intrinsics.width_px) == (50.0, 64)
    assert stats.received - base == 10
    assert dict(stats.dropped_by_reason) == {"invalid_header": 4, "undecodable": 4, "oversized": 1}


def test_zenoh_source_keeps_only_the_newest_frame(link):
    pub, sub, executor = link

    async def run():
        src = ZenohCameraSource(sub, KEY, max_payload_bytes=1_000_000, executor=executor)
        src.start(asyncio.get_running_loop())
        await wait_connected(pub, src)
        for seq in range(1, 6):
            pub.put(KEY, jpeg(value=10 * seq), attachment=header(seq))
        await asyncio.sleep(0.5)  # the consumer is busy: five frames arrive meanwhile
        frame = await src.next_frame(1.0)
        nothing = await src.next_frame(0.2)
        src.close()
        return frame, nothing, src.stats

    frame, nothing, stats = asyncio.run(run())
    assert frame.seq == 5 and nothing is None
    assert stats.superseded == 4


def test_opencv_source_reads_a_video_file_with_configured_intrinsics(tmp_path):
    path = tmp_path / "pad.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 50.0, (160, 120))
    assert writer.isOpened()
    for k in range(10):
        writer.write(np.full((120, 160, 3), 20 * k, np.uint8))
    writer.release()

    async def run():
        src = OpenCvCameraSource(parse_source(f"opencv:{path}"), CameraConfig(fov_deg=90.0))
        src.start(asyncio.get_running_loop())
        frames = []
        while (f := await src.next_frame(1.0)) is not None:
            frames.append(f)
        src.close()
        return frames, src.ended.is_set()

    frames, ended = asyncio.run(run())
    assert ended and 1 <= len(frames) <= 10
    f = frames[-1]
    assert f.image_bgr.shape == (120, 160, 3)
    assert (f.intrinsics.fx, f.intrinsics.cx, f.intrinsics.cy) == pytest.approx((80.0, 80.0, 60.0))
    assert parse_source("opencv:2") == 2


def test_opencv_source_that_cannot_open_is_named():
    src = OpenCvCameraSource("/nonexistent/video.avi", CameraConfig())
    with pytest.raises(RuntimeError, match="nonexistent"):
        src.start(asyncio.new_event_loop())
