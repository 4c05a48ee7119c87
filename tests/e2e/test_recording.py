"""A landing's MCAP recording, read back with the ``mcap`` reader: one real ``groundstation launch`` (SITL and
companion processes, lockstep), then its ``recording.mcap``: every channel with its Foxglove schema,
plausible counts, and the camera frames on the autopilot's clock, where truth's ``frame_seq`` points.
``view FILE`` summarises the same file."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest
from mcap.reader import make_reader

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).resolve().parents[2]
SCHEMAS = {
    "/camera/image": "foxglove.CompressedImage",
    "/camera/calibration": "foxglove.CameraCalibration",
    "/camera/frame": "vtol.CameraFrame",
    "/camera/detections": "foxglove.ImageAnnotations",
    "/camera/pad_truth": "foxglove.ImageAnnotations",
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/sim/truth": "vtol.SimTruth",
    "/companion/status": "vtol.CompanionStatus",
}


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("launch")
    cmd = [sys.executable, "-m", "groundstation", "launch", "--clock", "lockstep", "--start-ned", "4", "0", "-14",
           "--condition", "day", "--seed", "1", "--out", str(out)]  # fmt: skip
    run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=420)
    assert run.returncode in (0, 1), run.stderr[-3000:]  # 1: flew but missed; the recording is what counts
    assert f"recording: {out / 'recording.mcap'}" in run.stdout
    report = json.loads((out / "launch.json").read_text())
    assert report["recording"] == "recording.mcap"
    return out / "recording.mcap", report


def _read(path: Path):
    by_topic: dict[str, list] = defaultdict(list)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, msg in reader.iter_messages(log_time_order=True):
            body = json.loads(msg.data) if channel.message_encoding == "json" else None
            by_topic[channel.topic].append((msg.log_time, schema.name, body))
    return summary, by_topic


def test_channels_schemas_and_counts(recording):
    path, report = recording
    summary, msgs = _read(path)
    topics = {ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()}
    assert topics == SCHEMAS
    counts = {t: len(v) for t, v in msgs.items()}
    sim_s = report["duration_s"]
    assert counts["/camera/image"] >= 8 * sim_s  # 10 Hz camera
    assert counts["/camera/image"] == counts["/camera/frame"] == counts["/camera/calibration"]
    assert counts["/camera/detections"] >= 0.9 * counts["/camera/image"]  # lockstep: the companion sees each
    assert counts["/sim/truth"] == counts["/tf"] >= 18 * sim_s  # 20 Hz truth
    assert counts["/companion/status"] > 0 and counts["/scene"] >= 1
    phases = {b["phase"] for _, _, b in msgs["/companion/status"]}
    assert {"track", "land"} <= phases or {"final", "land"} <= phases, phases
    assert summary.statistics.channel_message_counts == {
        cid: counts[ch.topic] for cid, ch in summary.channels.items()
    }


def test_images_are_stamped_with_their_frames_on_the_autopilot_clock(recording):
    path, _ = recording
    _, msgs = _read(path)
    frames = {b["seq"]: b["stamp_us"] for _, _, b in msgs["/camera/frame"]}
    image_times = [t for t, _, _ in msgs["/camera/image"]]
    assert sorted(image_times) == sorted(us * 1000 for us in frames.values())
    checked = 0
    for t_ns, _, truth in msgs["/sim/truth"]:
        assert t_ns == round(truth["t_s"] * 1e6) * 1000  # truth logged at its own sim time
        k = truth["frame_seq"]
        if k in frames and k + 1 in frames:  # truth at t names the newest frame: stamp(k) <= t <= stamp(k+1)
            assert frames[k] <= round(truth["t_s"] * 1e6) <= frames[k + 1], (k, truth["t_s"])
            checked += 1
    assert checked >= 0.5 * len(msgs["/sim/truth"])
    # the companion's boxes are drawn on the frames they came from (from the first frame the recorder
    # received: its camera subscription may reach the SITL a few frames after the companion's does)
    first = min(image_times)
    dets = {t for t, _, _ in msgs["/camera/detections"] if t >= first}
    assert dets and dets <= set(image_times)
    assert {t for t, _, _ in msgs["/camera/pad_truth"] if t >= first} <= set(image_times)


def test_view_summarises_the_recording(recording):
    path, _ = recording
    out = subprocess.run([sys.executable, "-m", "groundstation", "view", str(path)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert "foxglove.CompressedImage" in out.stdout and "/companion/status" in out.stdout
