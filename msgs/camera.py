"""The public camera contract: ``vtol/{id}/camera/down/image``.

Payload: the encoded image bytes (JPEG by default). Attachment: a JSON header

    {"seq": int, "stamp_us": int, "width": int, "height": int, "encoding": "jpeg"|"png"|"mono8"|"bgr8",
     "fx": float, "fy": float, "cx": float, "cy": float}

``stamp_us`` is the capture time in microseconds on the autopilot's clock (time since boot, the clock
of MAVLink ``time_boot_ms``); in the simulator that is sim time. ``fx, fy, cx, cy`` are pinhole
intrinsics in pixels. The camera looks straight down the body z axis with image x along body +y (right)
and image y along body -x (backwards), so the top of the image points to the nose.
Anything that produces this (the SITL renderer, a CARLA bridge, a real camera driver) can feed the companion.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from msgs import _json
from msgs.errors import MessageError

ENCODINGS = ("jpeg", "png", "mono8", "bgr8")
MAX_DIM_PX = 8192
MAX_PAYLOAD_BYTES = 32 * 1024 * 1024


@dataclass(frozen=True)
class CameraHeader:
    seq: int
    stamp_us: int
    width: int
    height: int
    encoding: str
    fx: float
    fy: float
    cx: float
    cy: float

    def encode(self) -> bytes:
        return _json.dumps(asdict(self))

    @classmethod
    def decode(cls, data: bytes | str) -> CameraHeader:
        what = "camera header"
        o = _json.loads_object(data, what)
        enc = _json.req(o, "encoding", what)
        if enc not in ENCODINGS:
            raise MessageError(f"{what}: field 'encoding'={enc!r} not one of {ENCODINGS}")
        hdr = cls(
            seq=_json.as_int(_json.req(o, "seq", what), "seq", what, lo=0),
            stamp_us=_json.as_int(_json.req(o, "stamp_us", what), "stamp_us", what, lo=0),
            width=_json.as_int(_json.req(o, "width", what), "width", what, lo=1, hi=MAX_DIM_PX),
            height=_json.as_int(_json.req(o, "height", what), "height", what, lo=1, hi=MAX_DIM_PX),
            encoding=enc,
            fx=_json.as_float(_json.req(o, "fx", what), "fx", what),
            fy=_json.as_float(_json.req(o, "fy", what), "fy", what),
            cx=_json.as_float(_json.req(o, "cx", what), "cx", what),
            cy=_json.as_float(_json.req(o, "cy", what), "cy", what),
        )
        if hdr.fx <= 0 or hdr.fy <= 0:
            raise MessageError(f"{what}: focal lengths must be positive, got fx={hdr.fx}, fy={hdr.fy}")
        return hdr


@dataclass(frozen=True)
class CameraFrame:
    """A header and its still-encoded payload, as received."""

    header: CameraHeader
    payload: bytes

    @classmethod
    def from_wire(cls, payload: bytes, attachment: bytes | None) -> CameraFrame:
        if attachment is None:
            raise MessageError("camera frame: no attachment (the JSON header is required)")
        if len(payload) == 0:
            raise MessageError("camera frame: empty payload")
        if len(payload) > MAX_PAYLOAD_BYTES:
            raise MessageError(f"camera frame: payload of {len(payload)} bytes exceeds {MAX_PAYLOAD_BYTES}")
        return cls(CameraHeader.decode(attachment), bytes(payload))
