"""The contracts in ``msgs/`` as Foxglove messages: pure functions, no I/O.

Times are the autopilot's clock (sim time in the SITL): a camera frame's ``stamp_us``, a truth sample's
``t_s``, a status's ``stamp_us``. Frames of reference: ``map`` (east-north-up, what Foxglove's 3D panel
shows upright) → ``ned`` (local NED at home) → ``base_link`` (body FRD, from truth) → ``camera``
(optical: x right, y down the image, z along the body's down axis; the image top points to the nose).
"""

from __future__ import annotations

import math
from typing import Any

from foxglove import messages as fm

from msgs import CameraHeader, CompanionStatus, FrameDetections, MessageError, SimTruth

JPEG_QUALITY = 85  # raw frames are recorded as JPEG: 448x448 bgr8 is 600 kB, its JPEG about 40 kB
TLOF_SIZE_M = 20.0  # the vertiport's touchdown square (configs/world.yaml, pad.tlof_size_m)
VEHICLE_SIZE_M = (9.1, 14.5, 1.5)  # Lift+Cruise: length, wing span (47.5 ft), height, for the 3D panel
DETECTION_RGBA = (1.0, 0.85, 0.1, 1.0)  # yellow: every box the detector kept
TRACK_RGBA = (0.1, 1.0, 0.3, 1.0)  # green: the track the companion steers on
TRUTH_RGBA = (0.2, 0.6, 1.0, 0.9)  # blue: the true pad box in the frame
S2 = math.sqrt(0.5)
MAP_FROM_NED = fm.Quaternion(x=S2, y=S2, z=0.0, w=0.0)  # ENU <- NED: swap north/east, flip down
BASE_FROM_CAMERA = fm.Quaternion(x=0.0, y=0.0, z=S2, w=S2)  # camera x = body y, camera y = -body x


def stamp(us: int) -> fm.Timestamp:
    return fm.Timestamp(us // 1_000_000, (us % 1_000_000) * 1000)


def us_of_s(t_s: float) -> int:
    return round(t_s * 1e6)


def _color(rgba: tuple[float, float, float, float]) -> fm.Color:
    return fm.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def image(hdr: CameraHeader, payload: bytes) -> fm.CompressedImage:
    """A JPEG or PNG frame as it arrived; a raw one (bgr8, mono8: lockstep campaigns) JPEG-encoded here."""
    data, fmt = (payload, hdr.encoding) if hdr.encoding in ("jpeg", "png") else (_jpeg(hdr, payload), "jpeg")
    return fm.CompressedImage(timestamp=stamp(hdr.stamp_us), frame_id="camera", data=data, format=fmt)


def _jpeg(hdr: CameraHeader, payload: bytes) -> bytes:
    import cv2
    import numpy as np

    channels = 3 if hdr.encoding == "bgr8" else 1
    pixels = np.frombuffer(payload, np.uint8)
    if pixels.size != hdr.width * hdr.height * channels:
        raise MessageError(
            f"frame {hdr.seq}: {pixels.size} bytes for {hdr.width}x{hdr.height} {hdr.encoding}"
        )
    img = pixels.reshape(hdr.height, hdr.width, channels)
    ok, jpg = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise MessageError(f"frame {hdr.seq}: JPEG encoding failed")
    return jpg.tobytes()


def calibration(hdr: CameraHeader) -> fm.CameraCalibration:
    """Pinhole intrinsics, so the 3D panel can project the image and boxes from the camera frame."""
    k = [hdr.fx, 0.0, hdr.cx, 0.0, hdr.fy, hdr.cy, 0.0, 0.0, 1.0]
    p = [hdr.fx, 0.0, hdr.cx, 0.0, 0.0, hdr.fy, hdr.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return fm.CameraCalibration(
        timestamp=stamp(hdr.stamp_us), frame_id="camera", width=hdr.width, height=hdr.height,
        distortion_model="plumb_bob", D=[0.0] * 5, K=k, R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], P=p,
    )  # fmt: skip


def _box(box_px: tuple[float, ...], us: int, rgba: tuple[float, float, float, float], thickness: float):
    x0, y0, x1, y1 = box_px
    corners = [fm.Point2(x=x0, y=y0), fm.Point2(x=x1, y=y0), fm.Point2(x=x1, y=y1), fm.Point2(x=x0, y=y1)]
    return fm.PointsAnnotation(
        timestamp=stamp(us), type=fm.PointsAnnotationType.LineLoop, points=corners,
        outline_color=_color(rgba), thickness=thickness,
    )  # fmt: skip


def _label(text: str, box_px: tuple[float, ...], us: int, rgba: tuple[float, float, float, float]):
    return fm.TextAnnotation(
        timestamp=stamp(us), position=fm.Point2(x=box_px[0], y=max(0.0, box_px[1] - 4.0)), text=text,
        font_size=12.0, text_color=_color(rgba), background_color=fm.Color(r=0, g=0, b=0, a=0.6),
    )  # fmt: skip


def detections(d: FrameDetections) -> fm.ImageAnnotations:
    """Every kept box (thin, with its confidence) and the selected track (thick, with its id)."""
    points = [_box(b, d.stamp_us, DETECTION_RGBA, 1.5) for b in d.boxes_px]
    texts = [
        _label(f"{c:.2f}", b, d.stamp_us, DETECTION_RGBA)
        for b, c in zip(d.boxes_px, d.confidences, strict=True)
    ]
    if d.track_box_px is not None:
        points.append(_box(d.track_box_px, d.stamp_us, TRACK_RGBA, 3.0))
        texts.append(_label(f"track {d.track_id}", d.track_box_px, d.stamp_us, TRACK_RGBA))
    return fm.ImageAnnotations(points=points, texts=texts)


def truth_box(box_px: tuple[float, ...] | None, frame_stamp_us: int) -> fm.ImageAnnotations:
    """The true pad box in the frame it belongs to (empty when the pad is out of view)."""
    if box_px is None:
        return fm.ImageAnnotations()
    return fm.ImageAnnotations(points=[_box(box_px, frame_stamp_us, TRUTH_RGBA, 1.0)])


def transforms(t: SimTruth) -> fm.FrameTransforms:
    """map -> ned (fixed), ned -> base_link (the true pose), base_link -> camera (the belly mount)."""
    ts = stamp(us_of_s(t.t_s))
    w, x, y, z = t.quat_wxyz
    n, e, d = t.pos_ned_m
    return fm.FrameTransforms(transforms=[
        fm.FrameTransform(timestamp=ts, parent_frame_id="map", child_frame_id="ned",
                          translation=fm.Vector3(), rotation=MAP_FROM_NED),
        fm.FrameTransform(timestamp=ts, parent_frame_id="ned", child_frame_id="base_link",
                          translation=fm.Vector3(x=n, y=e, z=d), rotation=fm.Quaternion(x=x, y=y, z=z, w=w)),
        fm.FrameTransform(timestamp=ts, parent_frame_id="base_link", child_frame_id="camera",
                          translation=fm.Vector3(), rotation=BASE_FROM_CAMERA),
    ])  # fmt: skip


def scene(t: SimTruth) -> fm.SceneUpdate:
    """The pad's touchdown square in ``ned`` and the vehicle's outline locked to ``base_link``."""
    ts = stamp(us_of_s(t.t_s))
    level = fm.Quaternion(w=1.0)
    pn, pe, pd = t.pad_ned_m
    pad = fm.SceneEntity(
        timestamp=ts, frame_id="ned", id="pad",
        cubes=[fm.CubePrimitive(pose=fm.Pose(position=fm.Vector3(x=pn, y=pe, z=pd + 0.05), orientation=level),
                                size=fm.Vector3(x=TLOF_SIZE_M, y=TLOF_SIZE_M, z=0.1),
                                color=fm.Color(r=0.15, g=0.15, b=0.15, a=0.9))],
    )  # fmt: skip
    lx, ly, lz = VEHICLE_SIZE_M
    vehicle = fm.SceneEntity(
        timestamp=ts, frame_id="base_link", id="vehicle", frame_locked=True,
        cubes=[fm.CubePrimitive(pose=fm.Pose(position=fm.Vector3(), orientation=level),
                                size=fm.Vector3(x=lx, y=ly, z=lz), color=fm.Color(r=0.9, g=0.9, b=0.95, a=0.6))],
    )  # fmt: skip
    return fm.SceneUpdate(entities=[pad, vehicle])


def frame_json(hdr: CameraHeader, size_bytes: int) -> dict[str, Any]:
    return {"seq": hdr.seq, "stamp_us": hdr.stamp_us, "width": hdr.width, "height": hdr.height,
            "encoding": hdr.encoding, "bytes": size_bytes}  # fmt: skip


def truth_json(t: SimTruth) -> dict[str, Any]:
    return {
        "t_s": t.t_s, "pos_ned_m": list(t.pos_ned_m), "vel_ned_m_s": list(t.vel_ned_m_s), "mode": t.mode,
        "armed": t.armed, "landed": t.landed, "frame_seq": t.frame_seq, "condition": t.condition,
        "pad_ned_m": list(t.pad_ned_m),
    }  # fmt: skip


def status_json(s: CompanionStatus) -> dict[str, Any]:
    """Phase, setpoint, error and track as plottable fields (``cmd_vel_ned_m_s`` is the setpoint sent)."""
    return {
        "stamp_us": s.stamp_us, "phase": s.phase.value, "track_id": s.track_id, "confidence": s.confidence,
        "uncertainty_px": s.uncertainty_px, "error_ned_m": None if s.error_ned_m is None else list(s.error_ned_m),
        "cmd_vel_ned_m_s": None if s.cmd_vel_ned_m_s is None else list(s.cmd_vel_ned_m_s),
        "frames_received": s.frames_received, "frames_dropped": s.frames_dropped, "reason": s.reason,
    }  # fmt: skip


FRAME_SCHEMA = {
    "type": "object", "title": "vtol.CameraFrame",
    "properties": {
        "seq": {"type": "integer"}, "stamp_us": {"type": "integer"}, "width": {"type": "integer"},
        "height": {"type": "integer"}, "encoding": {"type": "string"}, "bytes": {"type": "integer"},
    },
}  # fmt: skip
TRUTH_SCHEMA = {
    "type": "object", "title": "vtol.SimTruth",
    "properties": {
        "t_s": {"type": "number"}, "pos_ned_m": {"type": "array", "items": {"type": "number"}},
        "vel_ned_m_s": {"type": "array", "items": {"type": "number"}}, "mode": {"type": "string"},
        "armed": {"type": "boolean"}, "landed": {"type": "boolean"}, "frame_seq": {"type": ["integer", "null"]},
        "condition": {"type": ["string", "null"]}, "pad_ned_m": {"type": "array", "items": {"type": "number"}},
    },
}  # fmt: skip
STATUS_SCHEMA = {
    "type": "object", "title": "vtol.CompanionStatus",
    "properties": {
        "stamp_us": {"type": "integer"}, "phase": {"type": "string"}, "track_id": {"type": ["integer", "null"]},
        "confidence": {"type": ["number", "null"]}, "uncertainty_px": {"type": ["number", "null"]},
        "error_ned_m": {"type": ["array", "null"], "items": {"type": "number"}},
        "cmd_vel_ned_m_s": {"type": ["array", "null"], "items": {"type": "number"}},
        "frames_received": {"type": "integer"}, "frames_dropped": {"type": "integer"},
        "reason": {"type": ["string", "null"]},
    },
}  # fmt: skip
