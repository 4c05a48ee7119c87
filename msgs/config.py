"""The one way every process loads its YAML config: validated, frozen, overridable from the command line.

Each process declares a pydantic model whose fields have a default, bounds and a unit in the description;
``load_config`` refuses unknown keys and out-of-range values with a message naming the field.
(This is the one module of ``msgs`` that needs more than numpy: pydantic and PyYAML.)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

T = TypeVar("T", bound=BaseModel)


class ConfigError(ValueError):
    """An invalid config: the message names the file, the field and what is allowed."""


class FrozenConfig(BaseModel):
    """Base for every config section: immutable, unknown keys refused."""

    model_config = ConfigDict(frozen=True, extra="forbid", validate_default=True)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def _dotted_to_nested(overrides: dict[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for dotted, value in overrides.items():
        node = nested
        parts = dotted.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return nested


def format_validation_error(exc: ValidationError, source: str) -> str:
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(root)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (not a field of this config)"
        lines.append(f"{source}: field '{loc}': {msg} (got {err.get('input')!r})")
    return "\n".join(lines)


def read_yaml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}")
    try:
        data = yaml.safe_load(p.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    return data


def load_config(model: type[T], path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> T:
    """Load ``path`` (YAML, may be None for all defaults), apply dotted ``overrides``, validate."""
    data = read_yaml(path) if path is not None else {}
    if overrides:
        data = _merge(data, _dotted_to_nested({k: v for k, v in overrides.items() if v is not None}))
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, str(path) if path else model.__name__)) from None
