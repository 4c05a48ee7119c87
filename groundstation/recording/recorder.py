"""Record a flight with Foxglove schemas: Zenoh in, Foxglove channels out, to an MCAP file and/or a
Foxglove WebSocket server.

A ``Recorder`` subscribes, on a Zenoh session that reaches the SITL (and, by gossip, the companion), to
the camera, ``sim/truth``, ``companion/status`` and ``companion/detections`` of one vehicle, and logs:

| topic | schema | from |
|---|---|---|
| `/camera/image` | foxglove.CompressedImage | camera frames, as received (JPEG; raw frames JPEG-encoded) |
| `/camera/calibration` | foxglove.CameraCalibration | the frames' intrinsics |
| `/camera/frame` | JSON | each frame's seq, stamp, size and encoding (truth's `frame_seq` refers to it) |
| `/camera/detections` | foxglove.ImageAnnotations | the detector's boxes and the selected track, per frame |
| `/camera/pad_truth` | foxglove.ImageAnnotations | the true pad box in each frame |
| `/tf` | foxglove.FrameTransforms | map → ned → base_link (true pose) → camera |
| `/scene` | foxglove.SceneUpdate | the pad's touchdown square, the vehicle |
| `/sim/truth` | JSON | position, velocity, mode, armed, landed |
| `/companion/status` | JSON | phase, setpoint (`cmd_vel_ned_m_s`), error, confidence |

Every message is logged at its own time on the autopilot's clock (sim time in the SITL), so camera,
boxes and pose line up in Foxglove whatever the wall-clock speed of the run. Subscriptions exist only
while a recording is open: a campaign that does not record pays nothing.
"""

from __future__ import annotations

import json
import logging
import threading
from collections import Counter
from pathlib import Path
from typing import Any

import foxglove
import zenoh
from foxglove import channels as fc

from groundstation.recording import convert
from msgs import CameraFrame, CompanionStatus, FrameDetections, Keys, MessageError, SimTruth

log = logging.getLogger(__name__)

SCENE_PERIOD_S = 1.0  # the scene is re-sent at this sim-time period, for viewers that join late
MAX_FRAME_STAMPS = 512  # frame seq -> stamp, for drawing the true pad box on its frame


def _json_channel(topic: str, schema: dict[str, Any], ctx: foxglove.Context) -> foxglove.Channel:
    fs = foxglove.Schema(name=schema["title"], encoding="jsonschema", data=json.dumps(schema).encode())
    return foxglove.Channel(topic, schema=fs, message_encoding="json", context=ctx)


class Recorder:
    """Logs one vehicle's Zenoh traffic as Foxglove channels into ``ctx``'s sinks (MCAP, WebSocket)."""

    def __init__(self, session: zenoh.Session, keys: Keys, ctx: foxglove.Context) -> None:
        self.session, self.keys, self.ctx = session, keys, ctx
        self.counts: Counter[str] = Counter()
        self._lock = threading.Lock()
        self._frame_stamps: dict[int, int] = {}
        self._last_scene_s = -float("inf")
        self._last_box_seq: int | None = None
        self.ch = {
            "image": fc.CompressedImageChannel("/camera/image", context=ctx),
            "calibration": fc.CameraCalibrationChannel("/camera/calibration", context=ctx),
            "detections": fc.ImageAnnotationsChannel("/camera/detections", context=ctx),
            "pad_truth": fc.ImageAnnotationsChannel("/camera/pad_truth", context=ctx),
            "tf": fc.FrameTransformsChannel("/tf", context=ctx),
            "scene": fc.SceneUpdateChannel("/scene", context=ctx),
            "frame": _json_channel("/camera/frame", convert.FRAME_SCHEMA, ctx),
            "truth": _json_channel("/sim/truth", convert.TRUTH_SCHEMA, ctx),
            "status": _json_channel("/companion/status", convert.STATUS_SCHEMA, ctx),
        }
        self._subs = [
            session.declare_subscriber(keys.camera_image, self._on_image),
            session.declare_subscriber(keys.sim_truth, self._on_truth),
            session.declare_subscriber(keys.companion_status, self._on_status),
            session.declare_subscriber(keys.companion_detections, self._on_detections),
        ]

    def _log(self, name: str, msg: Any, us: int) -> None:
        self.ch[name].log(msg, log_time=us * 1000)
        self.counts[name] += 1

    def _guard(self, what: str, fn, sample: zenoh.Sample) -> None:
        try:
            fn(sample)
        except MessageError as exc:
            self.counts["bad_samples"] += 1
            log.warning("recording %s: %s", what, exc)
        except Exception:  # a Zenoh callback must not die: the recording goes on without this sample
            self.counts["errors"] += 1
            log.exception("recording %s", what)

    def _on_image(self, sample: zenoh.Sample) -> None:
        self._guard("camera", self._image, sample)

    def _image(self, sample: zenoh.Sample) -> None:
        att = sample.attachment.to_bytes() if sample.attachment is not None else None
        frame = CameraFrame.from_wire(sample.payload.to_bytes(), att)
        hdr = frame.header
        with self._lock:
            self._frame_stamps[hdr.seq] = hdr.stamp_us
            if len(self._frame_stamps) > MAX_FRAME_STAMPS:
                self._frame_stamps.pop(next(iter(self._frame_stamps)))
        self._log("image", convert.image(hdr, frame.payload), hdr.stamp_us)
        self._log("calibration", convert.calibration(hdr), hdr.stamp_us)
        self._log("frame", convert.frame_json(hdr, len(frame.payload)), hdr.stamp_us)

    def _on_truth(self, sample: zenoh.Sample) -> None:
        self._guard("truth", self._truth, sample)

    def _truth(self, sample: zenoh.Sample) -> None:
        t = SimTruth.decode(sample.payload.to_bytes())
        us = convert.us_of_s(t.t_s)
        self._log("tf", convert.transforms(t), us)
        self._log("truth", convert.truth_json(t), us)
        if t.t_s - self._last_scene_s >= SCENE_PERIOD_S or t.t_s < self._last_scene_s:
            self._last_scene_s = t.t_s
            self._log("scene", convert.scene(t), us)
        if t.frame_seq is not None and t.frame_seq != self._last_box_seq:
            with self._lock:
                frame_us = self._frame_stamps.get(t.frame_seq)
            if frame_us is not None:  # the true box belongs to that frame: draw it at the frame's stamp
                self._last_box_seq = t.frame_seq
                self._log("pad_truth", convert.truth_box(t.pad_box_px, frame_us), frame_us)

    def _on_status(self, sample: zenoh.Sample) -> None:
        self._guard("status", self._status, sample)

    def _status(self, sample: zenoh.Sample) -> None:
        s = CompanionStatus.decode(sample.payload.to_bytes())
        if s.stamp_us > 0:  # before its first frame the companion has no autopilot time to give
            self._log("status", convert.status_json(s), s.stamp_us)

    def _on_detections(self, sample: zenoh.Sample) -> None:
        self._guard("detections", self._detections, sample)

    def _detections(self, sample: zenoh.Sample) -> None:
        d = FrameDetections.decode(sample.payload.to_bytes())
        self._log("detections", convert.detections(d), d.stamp_us)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._subs = []
        for ch in self.ch.values():
            ch.close()


class McapRecording:
    """One MCAP file of one vehicle's flight; ``close()`` finishes the file (its summary and index)."""

    def __init__(self, session: zenoh.Session, keys: Keys, path: Path) -> None:
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self.ctx = foxglove.Context()
        self.writer = foxglove.open_mcap(str(path), allow_overwrite=True, context=self.ctx)
        self.recorder = Recorder(session, keys, self.ctx)

    def close(self) -> dict[str, int]:
        self.recorder.close()
        self.writer.close()
        log.info("recording %s: %s", self.path, dict(self.recorder.counts))
        return dict(self.recorder.counts)
