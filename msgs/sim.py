"""Simulation-only contracts: ``sim/control`` (queryable) and ``sim/truth`` (published, >= 20 Hz sim time).

These never reach the companion: it must fly on what a real aircraft has (camera and autopilot telemetry).

Control request JSON: ``{"op": "reset", "start_ned_m": [n, e, d], "yaw_deg": y, "condition": "night",
"seed": s}`` (spawns hovering there, armed, in Hold; fields other than op optional), ``{"op": "pause"}``,
``{"op": "resume"}``, ``{"op": "step", "duration_s": t}`` (while paused, advance t seconds of sim time),
``{"op": "camera", "enabled": bool}``. Reply: ``{"ok": true, ...}`` or ``{"ok": false, "error": "..."}``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from msgs import _json
from msgs.errors import MessageError


class SimOp(StrEnum):
    RESET = "reset"
    PAUSE = "pause"
    RESUME = "resume"
    STEP = "step"
    CAMERA = "camera"


@dataclass(frozen=True)
class SimControlRequest:
    op: SimOp
    start_ned_m: tuple[float, float, float] | None = None
    yaw_deg: float | None = None
    condition: str | None = None
    seed: int | None = None
    duration_s: float | None = None
    enabled: bool | None = None

    def encode(self) -> bytes:
        o: dict[str, Any] = {"op": self.op.value}
        for k in ("start_ned_m", "yaw_deg", "condition", "seed", "duration_s", "enabled"):
            v = getattr(self, k)
            if v is not None:
                o[k] = list(v) if isinstance(v, tuple) else v
        return _json.dumps(o)

    @classmethod
    def decode(cls, data: bytes | str) -> SimControlRequest:
        what = "sim control request"
        o = _json.loads_object(data, what)
        op_raw = _json.req(o, "op", what)
        try:
            op = SimOp(op_raw)
        except ValueError:
            raise MessageError(f"{what}: unknown op {op_raw!r}; one of {[m.value for m in SimOp]}") from None
        known = {"op", "start_ned_m", "yaw_deg", "condition", "seed", "duration_s", "enabled"}
        extra = set(o) - known
        if extra:
            raise MessageError(f"{what}: unknown field(s) {sorted(extra)}")
        cond = o.get("condition")
        if cond is not None and not isinstance(cond, str):
            raise MessageError(f"{what}: field 'condition' must be a string, got {cond!r}")
        enabled = o.get("enabled")
        if enabled is not None and not isinstance(enabled, bool):
            raise MessageError(f"{what}: field 'enabled' must be true or false, got {enabled!r}")
        dur = o.get("duration_s")
        return cls(
            op=op,
            start_ned_m=_json.opt_vec(o.get("start_ned_m"), "start_ned_m", what, 3),  # type: ignore[arg-type]
            yaw_deg=None if o.get("yaw_deg") is None else _json.as_float(o["yaw_deg"], "yaw_deg", what),
            condition=cond,
            seed=None if o.get("seed") is None else _json.as_int(o["seed"], "seed", what, lo=0),
            duration_s=None if dur is None else _json.as_float(dur, "duration_s", what),
            enabled=enabled,
        )


@dataclass(frozen=True)
class SimControlReply:
    ok: bool
    error: str | None = None
    data: dict[str, Any] = field(default_factory=dict)

    def encode(self) -> bytes:
        o: dict[str, Any] = {"ok": self.ok, **self.data}
        if self.error is not None:
            o["error"] = self.error
        return _json.dumps(o)

    @classmethod
    def decode(cls, data: bytes | str) -> SimControlReply:
        what = "sim control reply"
        o = _json.loads_object(data, what)
        ok = _json.req(o, "ok", what)
        if not isinstance(ok, bool):
            raise MessageError(f"{what}: field 'ok' must be true or false")
        err = o.pop("error", None)
        o.pop("ok")
        return cls(ok=ok, error=err, data=o)


@dataclass(frozen=True)
class SimTruth:
    """Ground truth of one vehicle at sim time ``t_s``. Positions in local NED (origin at home), metres.

    ``pad_box_px`` is the true pad box in the latest camera frame ``[x0, y0, x1, y1]`` (pixels) or None
    when the pad is out of view; ``frame_seq`` is that frame's seq.
    """

    t_s: float
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float]
    landed: bool
    armed: bool
    mode: str
    pad_ned_m: tuple[float, float, float]
    pad_box_px: tuple[float, float, float, float] | None = None
    frame_seq: int | None = None
    condition: str | None = None

    def encode(self) -> bytes:
        o = {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
        return _json.dumps(o)

    @classmethod
    def decode(cls, data: bytes | str) -> SimTruth:
        what = "sim truth"
        o = _json.loads_object(data, what)
        fs = o.get("frame_seq")
        return cls(
            t_s=_json.as_float(_json.req(o, "t_s", what), "t_s", what),
            pos_ned_m=_json.as_vec(_json.req(o, "pos_ned_m", what), "pos_ned_m", what, 3),  # type: ignore[arg-type]
            vel_ned_m_s=_json.as_vec(_json.req(o, "vel_ned_m_s", what), "vel_ned_m_s", what, 3),  # type: ignore[arg-type]
            quat_wxyz=_json.as_vec(_json.req(o, "quat_wxyz", what), "quat_wxyz", what, 4),  # type: ignore[arg-type]
            landed=bool(_json.req(o, "landed", what)),
            armed=bool(_json.req(o, "armed", what)),
            mode=str(_json.req(o, "mode", what)),
            pad_ned_m=_json.as_vec(_json.req(o, "pad_ned_m", what), "pad_ned_m", what, 3),  # type: ignore[arg-type]
            pad_box_px=_json.opt_vec(o.get("pad_box_px"), "pad_box_px", what, 4),  # type: ignore[arg-type]
            frame_seq=None if fs is None else _json.as_int(fs, "frame_seq", what, lo=0),
            condition=o.get("condition"),
        )
