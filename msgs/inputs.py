"""Checks of what a command is given, run before anything starts: each raises :class:`msgs.cli.UsageError`
naming the argument, the value and what is allowed. Standard library and pydantic only (no torch, JAX,
OpenCV): a refusal must cost well under a second.

Nothing here writes a file, creates a folder or keeps a socket: the port check binds and closes at once.
"""

from __future__ import annotations

import csv
import errno
import json
import math
import os
import pickle
import socket
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, get_args, get_origin

from pydantic import BaseModel

from msgs.cli import UsageError, closest, listing

REPO_ROOT = Path(__file__).resolve().parents[1]
CONDITIONS_DIR = REPO_ROOT / "configs" / "conditions"
CHECKPOINT_FORMAT = "helipad-detector/1"  # companion.perception.detector.CHECKPOINT_FORMAT (tested equal)
ENSEMBLE_MANIFEST = "ensemble.json"  # companion.perception.detector.ENSEMBLE_MANIFEST


# -- names and numbers -------------------------------------------------------------------------------


def conditions_available(conditions_dir: Path = CONDITIONS_DIR) -> list[str]:
    return sorted(p.stem for p in conditions_dir.glob("*.yaml"))


def check_condition(arg: str, name: Any, conditions_dir: Path = CONDITIONS_DIR) -> str:
    """A condition preset: a file configs/conditions/NAME.yaml."""
    have = conditions_available(conditions_dir)
    if not isinstance(name, str) or name not in have:
        raise UsageError(arg, name, listing(have), why="no such condition in configs/conditions/")
    return name


def check_range(arg: str, value: float | int, lo: float | None, hi: float | None, unit: str = "") -> None:
    """lo <= value <= hi (either bound None: open), finite."""
    bad = not math.isfinite(value) or (lo is not None and value < lo) or (hi is not None and value > hi)
    if bad:
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise UsageError(arg, value, f"{lo_s} to {hi_s}{(' ' + unit) if unit else ''}")


SITL_MIN_HEIGHT_M = 2.0  # sitl.app.config.ScenarioConfig: a start needs D <= -2 m
SITL_MAX_HEIGHT_M = 3000.0


def check_start_ned(arg: str, ned: Any, extent_m: float) -> None:
    """A start above the ground and over the world: -3000 <= D <= -2 m (the SITL's start box) and
    |N|, |E| <= ``extent_m`` (the world's extent: beyond it the camera sees nothing)."""
    try:
        n, e, d = (float(v) for v in ned)
    except (TypeError, ValueError):
        raise UsageError(arg, ned, "three numbers N E D, m") from None
    ok = max(abs(n), abs(e)) <= extent_m and -SITL_MAX_HEIGHT_M <= d <= -SITL_MIN_HEIGHT_M
    if not ok:
        raise UsageError(
            arg, f"<{n:g} {e:g} {d:g}>",
            f"|N|, |E| <= {extent_m:g} m (the world's extent) and -{SITL_MAX_HEIGHT_M:g} <= D <= "
            f"-{SITL_MIN_HEIGHT_M:g} m (NED: D negative is above the pad)",
        )  # fmt: skip


# -- files and folders -------------------------------------------------------------------------------


def check_file(arg: str, path: str | os.PathLike, what: str = "a readable file") -> Path:
    p = Path(path)
    if not p.exists():
        raise UsageError(arg, str(path), what, why="no such file")
    if not p.is_file():
        raise UsageError(arg, str(path), what, why="not a file")
    if not os.access(p, os.R_OK):
        raise UsageError(arg, str(path), what, why="not readable")
    return p


def check_dir(arg: str, path: str | os.PathLike, what: str = "an existing folder") -> Path:
    p = Path(path)
    if not p.is_dir():
        raise UsageError(arg, str(path), what, why="no such folder" if not p.exists() else "not a folder")
    if not os.access(p, os.R_OK | os.X_OK):
        raise UsageError(arg, str(path), what, why="not readable")
    return p


def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_out_dir(arg: str, path: str | os.PathLike) -> Path:
    """A folder this command may create or write into (nothing is created here)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(arg, str(path), "a folder (new or existing)", why="exists and is not a folder")
    base = _nearest_existing(p)
    if not base.is_dir():
        raise UsageError(arg, str(path), "a folder (new or existing)", why=f"{base} is a file")
    if not os.access(base, os.W_OK | os.X_OK):
        raise UsageError(arg, str(path), "a writable folder", why=f"{base} is not writable")
    return p


def check_out_file(arg: str, path: str | os.PathLike) -> Path:
    """A file this command may write (its folder may not exist yet; nothing is created here)."""
    p = Path(path)
    if p.is_dir():
        raise UsageError(arg, str(path), "a file path", why="is a folder")
    base = _nearest_existing(p.parent)
    if not base.is_dir():
        raise UsageError(arg, str(path), "a file path", why=f"{base} is a file")
    if not os.access(base, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise UsageError(arg, str(path), "a writable file path", why="not writable")
    return p


def check_csv(arg: str, path: str | os.PathLike, required_columns: Iterable[str]) -> Path:
    p = check_file(arg, path, "a CSV file")
    try:
        with p.open(newline="") as f:
            header = next(csv.reader(f), None)
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise UsageError(arg, str(path), "a CSV file", why=f"unreadable: {exc}") from None
    missing = [c for c in required_columns if c not in (header or [])]
    if missing:
        raise UsageError(
            arg,
            str(path),
            f"a CSV with columns {listing(required_columns, 20)}",
            why=f"missing {listing(missing)}",
        )
    return p


# -- detector checkpoints ----------------------------------------------------------------------------


class _Stub:
    def __init__(self, *a: Any, **k: Any) -> None:
        pass

    def __setstate__(self, state: Any) -> None:
        pass


def _stub_factory(*a: Any, **k: Any) -> _Stub:
    return _Stub()


class _CheckpointUnpickler(pickle.Unpickler):
    """Reads a torch zip checkpoint's pickle without torch: tensors become stubs, storages names."""

    SAFE = {("collections", "OrderedDict")}

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self.SAFE:
            return super().find_class(module, name)
        if module.startswith("torch"):
            return _stub_factory
        raise pickle.UnpicklingError(f"unexpected global {module}.{name}")

    def persistent_load(self, pid: Any) -> Any:
        self.storage_keys.append(str(pid[2]) if isinstance(pid, tuple) and len(pid) > 2 else str(pid))
        return _Stub()


def checkpoint_problem(path: Path) -> str | None:
    """Why ``path`` is not a loadable detector checkpoint, or None (format, config, every tensor's bytes)."""
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            pkl = next((n for n in names if n.endswith("/data.pkl") or n == "data.pkl"), None)
            if pkl is None:
                return "not a torch checkpoint (no data.pkl)"
            bad = z.testzip()
            if bad is not None:
                return f"corrupt (CRC error in {bad})"
            up = _CheckpointUnpickler(z.open(pkl))
            up.storage_keys = []  # type: ignore[attr-defined]
            payload = up.load()
            prefix = pkl[: -len("data.pkl")]
            missing = [k for k in up.storage_keys if f"{prefix}data/{k}" not in names]  # type: ignore[attr-defined]
    except zipfile.BadZipFile:
        return "not a torch checkpoint (not a zip archive, or truncated)"
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError, IndexError) as exc:
        return f"not a readable checkpoint ({type(exc).__name__}: {exc})"
    except OSError as exc:
        return f"unreadable ({exc})"
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        fmt = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        return f"not a {CHECKPOINT_FORMAT} checkpoint (format {fmt!r})"
    if not isinstance(payload.get("config"), dict) or not isinstance(payload.get("state_dict"), Mapping):
        return "checkpoint lacks its config or state_dict"
    if not payload["state_dict"]:
        return "checkpoint has no weights"
    if missing:
        return f"corrupt (tensor data {missing[0]} missing)"
    return None


def check_model(arg: str, path: Any) -> Path:
    """A detector: a ``.pt`` checkpoint, an ``.onnx`` file, or an ensemble folder with ensemble.json."""
    allowed = f"a {CHECKPOINT_FORMAT} checkpoint (.pt), an .onnx file, or an ensemble folder with {ENSEMBLE_MANIFEST}"
    if not isinstance(path, str | os.PathLike) or not str(path):
        raise UsageError(arg, path, allowed)
    p = Path(path)
    if not p.exists():
        raise UsageError(arg, str(path), allowed, why="no such file")
    if p.is_dir():
        manifest = p / ENSEMBLE_MANIFEST
        try:
            members = json.loads(manifest.read_text())["members"]
            assert isinstance(members, list) and members and all(isinstance(m, str) for m in members)
        except (OSError, ValueError, KeyError, TypeError, AssertionError):
            raise UsageError(
                arg, str(path), allowed, why=f"folder without a valid {ENSEMBLE_MANIFEST}"
            ) from None
        for m in members:
            if (why := checkpoint_problem(p / m) if (p / m).is_file() else "missing") is not None:
                raise UsageError(arg, str(path), allowed, why=f"ensemble member {m}: {why}")
        return p
    check_file(arg, p, allowed)
    if p.suffix == ".onnx":
        if p.stat().st_size == 0:
            raise UsageError(arg, str(path), allowed, why="empty file")
        return p
    if (why := checkpoint_problem(p)) is not None:
        raise UsageError(arg, str(path), allowed, why=why)
    return p


# -- ports -------------------------------------------------------------------------------------------


def check_port(
    arg: str, port: Any, host: str = "127.0.0.1", kind: str = "tcp", must_be_free: bool = True
) -> int:
    """A port number in 1-65535 that (``must_be_free``) nothing on ``host`` holds yet."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise UsageError(arg, port, "a port number 1-65535")
    if not must_be_free:
        return port
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM if kind == "tcp" else socket.SOCK_DGRAM)
    try:
        if kind == "tcp":
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT is no owner
        sock.bind((host, port))
    except OSError as exc:
        why = "already in use" if exc.errno == errno.EADDRINUSE else exc.strerror or str(exc)
        raise UsageError(arg, port, f"a free {kind.upper()} port on {host}", why=why) from None
    finally:
        sock.close()
    return port


# -- config overrides (--set KEY=VALUE) --------------------------------------------------------------


def config_keys(model: type[BaseModel], prefix: str = "") -> list[str]:
    """Every dotted field path of a pydantic config (nested sections expanded)."""
    keys = []
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        keys.append(path)
        sub = _section(field.annotation)
        if sub is not None:
            keys += config_keys(sub, path + ".")
    return keys


def _section(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for a in get_args(annotation) if get_origin(annotation) is not None else ():
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return None


def check_override_keys(model: type[BaseModel], keys: Iterable[str], arg: str = "--set") -> None:
    """Every dotted key names a field (or lies inside a free-form mapping field); else the nearest keys."""
    valid = config_keys(model)
    for key in keys:
        node: type[BaseModel] | None = model
        parts = key.split(".")
        for i, part in enumerate(parts):
            if node is None:  # inside a dict-valued field: free-form keys
                break
            field = node.model_fields.get(part)
            if field is None:
                raise UsageError(
                    arg, key, f"a config field; nearest: {listing(closest(key, valid))}", why="unknown key"
                )
            node = _section(field.annotation)
            if node is None and i < len(parts) - 1 and not _is_mapping(field.annotation):
                why = f"unknown key: {'.'.join(parts[: i + 1])} has no sub-keys"
                raise UsageError(
                    arg, key, f"a config field; nearest: {listing(closest(key, valid))}", why=why
                )


def _is_mapping(annotation: Any) -> bool:
    origin = get_origin(annotation) or annotation
    return origin in (dict, Mapping) or any(
        _is_mapping(a) for a in get_args(annotation) if get_origin(annotation)
    )


# -- endpoints and URLs ------------------------------------------------------------------------------


def check_endpoint(arg: str, endpoint: Any, must_be_free: bool = False) -> tuple[str, int]:
    """A Zenoh endpoint ``tcp/HOST:PORT`` (or udp/, quic/); with ``must_be_free`` nothing holds the port."""
    allowed = "a Zenoh endpoint like tcp/127.0.0.1:7447"
    text = str(endpoint)
    proto, sep, addr = text.partition("/")
    host, colon, port_s = addr.rpartition(":")
    if (
        not sep
        or proto not in ("tcp", "udp", "quic", "tls", "ws")
        or not colon
        or not host
        or not port_s.isdigit()
    ):
        raise UsageError(arg, text, allowed)
    port = int(port_s)
    if not 1 <= port <= 65535:
        raise UsageError(arg, text, allowed, why="port out of 1-65535")
    if must_be_free:
        check_port(arg, port, host.strip("[]"), "udp" if proto == "udp" else "tcp")
    return host, port


MAVSDK_SCHEMES = ("udpin", "udpout", "udp", "tcpin", "tcpout", "tcp", "serial")


def check_mavsdk_url(arg: str, url: Any) -> str:
    """A MAVSDK connection URL: udpin://HOST:PORT, tcpout://HOST:PORT, serial:///dev/X[:BAUD]."""
    allowed = "a MAVSDK URL like udpin://0.0.0.0:14540 or serial:///dev/ttyACM0:921600"
    text = str(url)
    scheme, sep, rest = text.partition("://")
    if not sep or scheme not in MAVSDK_SCHEMES or not rest:
        raise UsageError(arg, text, allowed)
    if scheme != "serial":
        host, colon, port_s = rest.rpartition(":")
        if not colon or not port_s.isdigit() or not 1 <= int(port_s) <= 65535:
            raise UsageError(arg, text, allowed, why="need HOST:PORT with a port 1-65535")
    return text
