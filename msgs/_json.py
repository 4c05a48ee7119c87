"""Small helpers shared by the JSON contracts: strict field access with messages that name the field."""

from __future__ import annotations

import json
import math
from typing import Any

from msgs.errors import MessageError


def loads_object(data: bytes | str, what: str) -> dict[str, Any]:
    try:
        obj = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MessageError(f"{what}: not valid JSON ({exc})") from None
    if not isinstance(obj, dict):
        raise MessageError(f"{what}: expected a JSON object, got {type(obj).__name__}")
    return obj


def dumps(obj: dict[str, Any]) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def req(obj: dict[str, Any], key: str, what: str) -> Any:
    if key not in obj:
        raise MessageError(f"{what}: missing field '{key}'")
    return obj[key]


def as_int(value: Any, key: str, what: str, lo: int | None = None, hi: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise MessageError(f"{what}: field '{key}' must be an integer, got {value!r}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise MessageError(f"{what}: field '{key}'={value} outside [{lo}, {hi}]")
    return value


def as_float(value: Any, key: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MessageError(f"{what}: field '{key}' must be a finite number, got {value!r}")
    return float(value)


def as_vec(value: Any, key: str, what: str, n: int) -> tuple[float, ...]:
    if not isinstance(value, list | tuple) or len(value) != n:
        raise MessageError(f"{what}: field '{key}' must be a list of {n} numbers, got {value!r}")
    return tuple(as_float(v, key, what) for v in value)


def opt_vec(value: Any, key: str, what: str, n: int) -> tuple[float, ...] | None:
    return None if value is None else as_vec(value, key, what, n)
