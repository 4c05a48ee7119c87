"""Companion contracts: ``companion/command`` (queryable), ``companion/status`` (10 Hz) and
``companion/detections`` (one per camera frame looked at).

Command JSON: ``{"op": "land"}`` or ``{"op": "abort"}``; reply ``{"ok": true, "phase": ...}`` or
``{"ok": false, "error": "..."}`` (the reply type is msgs.sim.SimControlReply's shape, reused).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

from msgs import _json
from msgs.errors import MessageError


class CompanionPhase(StrEnum):
    WAIT_LINK = "wait_link"
    WAIT_HEALTH = "wait_health"
    TAKEOFF = "takeoff"
    HOLD = "hold"
    ACQUIRE = "acquire"
    TRACK = "track"
    FINAL = "final"
    LAND = "land"
    DONE = "done"
    FAILSAFE_HOLD = "failsafe_hold"
    ABORTED = "aborted"


class CompanionOp(StrEnum):
    LAND = "land"
    ABORT = "abort"


@dataclass(frozen=True)
class CompanionCommand:
    op: CompanionOp

    def encode(self) -> bytes:
        return _json.dumps({"op": self.op.value})

    @classmethod
    def decode(cls, data: bytes | str) -> CompanionCommand:
        what = "companion command"
        o = _json.loads_object(data, what)
        raw = _json.req(o, "op", what)
        try:
            return cls(CompanionOp(raw))
        except ValueError:
            raise MessageError(
                f"{what}: unknown op {raw!r}; one of {[m.value for m in CompanionOp]}"
            ) from None


@dataclass(frozen=True)
class CompanionStatus:
    """What the companion is doing. Boxes are ``[x0, y0, x1, y1]`` pixels; error and command in NED."""

    stamp_us: int
    phase: CompanionPhase
    track_id: int | None = None
    track_box_px: tuple[float, float, float, float] | None = None
    confidence: float | None = None
    uncertainty_px: float | None = None
    error_ned_m: tuple[float, float, float] | None = None
    cmd_vel_ned_m_s: tuple[float, float, float] | None = None
    frames_received: int = 0
    frames_dropped: int = 0
    reason: str | None = None

    def encode(self) -> bytes:
        o = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
        o["phase"] = self.phase.value
        return _json.dumps(o)

    @classmethod
    def decode(cls, data: bytes | str) -> CompanionStatus:
        what = "companion status"
        o = _json.loads_object(data, what)
        raw = _json.req(o, "phase", what)
        try:
            phase = CompanionPhase(raw)
        except ValueError:
            raise MessageError(f"{what}: unknown phase {raw!r}") from None
        conf, unc, tid = o.get("confidence"), o.get("uncertainty_px"), o.get("track_id")
        return cls(
            stamp_us=_json.as_int(_json.req(o, "stamp_us", what), "stamp_us", what, lo=0),
            phase=phase,
            track_id=None if tid is None else _json.as_int(tid, "track_id", what),
            track_box_px=_json.opt_vec(o.get("track_box_px"), "track_box_px", what, 4),  # type: ignore[arg-type]
            confidence=None if conf is None else _json.as_float(conf, "confidence", what),
            uncertainty_px=None if unc is None else _json.as_float(unc, "uncertainty_px", what),
            error_ned_m=_json.opt_vec(o.get("error_ned_m"), "error_ned_m", what, 3),  # type: ignore[arg-type]
            cmd_vel_ned_m_s=_json.opt_vec(o.get("cmd_vel_ned_m_s"), "cmd_vel_ned_m_s", what, 3),  # type: ignore[arg-type]
            frames_received=_json.as_int(o.get("frames_received", 0), "frames_received", what, lo=0),
            frames_dropped=_json.as_int(o.get("frames_dropped", 0), "frames_dropped", what, lo=0),
            reason=o.get("reason"),
        )


@dataclass(frozen=True)
class FrameDetections:
    """What the companion saw in camera frame ``seq``: the detector's boxes at or above its minimum
    confidence, and the track it steers on. ``stamp_us`` is the frame's own stamp (the autopilot's clock),
    so a recording draws the boxes on the frame they came from. Boxes are ``[x0, y0, x1, y1]`` pixels."""

    seq: int
    stamp_us: int
    boxes_px: tuple[tuple[float, float, float, float], ...] = ()
    confidences: tuple[float, ...] = ()
    track_id: int | None = None
    track_box_px: tuple[float, float, float, float] | None = None

    def encode(self) -> bytes:
        return _json.dumps({
            "seq": self.seq, "stamp_us": self.stamp_us, "boxes_px": [list(b) for b in self.boxes_px],
            "confidences": list(self.confidences), "track_id": self.track_id,
            "track_box_px": None if self.track_box_px is None else list(self.track_box_px),
        })  # fmt: skip

    @classmethod
    def decode(cls, data: bytes | str) -> FrameDetections:
        what = "frame detections"
        o = _json.loads_object(data, what)
        boxes = o.get("boxes_px") or []
        confs = o.get("confidences") or []
        if not isinstance(boxes, list) or not isinstance(confs, list) or len(boxes) != len(confs):
            raise MessageError(f"{what}: 'boxes_px' and 'confidences' must be lists of equal length")
        tid = o.get("track_id")
        return cls(
            seq=_json.as_int(_json.req(o, "seq", what), "seq", what, lo=0),
            stamp_us=_json.as_int(_json.req(o, "stamp_us", what), "stamp_us", what, lo=0),
            boxes_px=tuple(_json.as_vec(b, "boxes_px", what, 4) for b in boxes),  # type: ignore[misc]
            confidences=tuple(_json.as_float(c, "confidences", what) for c in confs),
            track_id=None if tid is None else _json.as_int(tid, "track_id", what),
            track_box_px=_json.opt_vec(o.get("track_box_px"), "track_box_px", what, 4),  # type: ignore[arg-type]
        )
