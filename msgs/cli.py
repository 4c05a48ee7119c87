"""The front door every command shares: exit codes, one-line refusals, and a guard around ``main``.

Every entry point (``python -m sitl``, ``companion``, ``groundstation ...``, ``bo_service ...``,
``sitl.camera ...``, ``sitl.vehicle ...``) exits with one of :class:`ExitCode` (docs/cli.md has the
table) and refuses bad input with exactly one line on stderr that names the argument, what was given
and what is allowed, before it starts a process, opens a port or writes a file:

    python -m groundstation campaign: --condition: got 'monsoon'; allowed: day, dusk, fog, night, ...

A user's mistake never prints a traceback; a bug does, into a log file, and one line says so and where.
This module imports only the standard library and ``msgs.config`` (pydantic), so a refusal costs no torch
or JAX import.
"""

from __future__ import annotations

import argparse
import difflib
import enum
import os
import re
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from msgs.config import ConfigError


class ExitCode(enum.IntEnum):
    """What a command's exit status means, the same for every command (docs/cli.md)."""

    OK = 0  # done, and the outcome succeeded
    FAILED = 1  # ran to the end, and the outcome failed (launch: the landing failed)
    USAGE = 2  # input refused before anything started
    INFRA = 3  # a child process or the infrastructure failed (or a bug: see the crash log)
    INTERRUPTED = 130  # SIGINT / SIGTERM


class _Raw(str):
    """A value already shown as its repr (UsageError prints it as is)."""


class UsageError(ValueError):
    """Bad input: ``arg`` (a flag or config field), what was ``given`` and what is ``allowed``."""

    def __init__(self, arg: str, given: Any, allowed: str, why: str = "") -> None:
        self.arg, self.given, self.allowed, self.why = arg, given, allowed, why
        shown = (
            given
            if isinstance(given, _Raw) or (isinstance(given, str) and given.startswith("<"))
            else repr(given)
        )
        text = (
            f"{arg}: got {shown}"
            + (f" ({why})" if why else "")
            + (f"; allowed: {allowed}" if allowed else "")
        )
        super().__init__(one_line(text))


class _Plain(UsageError):
    """A refusal whose message is already complete (a config loader's own sentence)."""

    def __init__(self, text: str) -> None:
        ValueError.__init__(self, text)


def one_line(text: str) -> str:
    """Collapse a (possibly multi-line) message into one line."""
    return "; ".join(part.strip() for part in str(text).splitlines() if part.strip())


def closest(word: str, candidates: Iterable[str], n: int = 3) -> list[str]:
    """The nearest valid names to ``word`` (difflib ratio), best first; at least one when any exist."""
    pool = sorted(set(candidates))
    near = difflib.get_close_matches(word, pool, n=n, cutoff=0.5)
    if not near and pool:  # match on the last dotted part (a field in the wrong section)
        tail = word.rsplit(".", 1)[-1]
        near = [c for c in pool if c.rsplit(".", 1)[-1] == tail][:n]
        near = near or difflib.get_close_matches(word, pool, n=n, cutoff=0.0)
    return near


def listing(items: Iterable[Any], limit: int = 12) -> str:
    items = [str(i) for i in items]
    return ", ".join(items[:limit]) + (f", ... ({len(items)} in all)" if len(items) > limit else "")


_ARGPARSE_REWRITES: tuple[tuple[re.Pattern[str], str], ...] = (
    (re.compile(r"^argument (\S+?)(?:/\S+)?: invalid int value: (.*)$"), r"\1: got \2; allowed: an integer"),
    (re.compile(r"^argument (\S+?)(?:/\S+)?: invalid float value: (.*)$"), r"\1: got \2; allowed: a number"),
    (
        re.compile(r"^argument (\S+?)(?:/\S+)?: invalid choice: (.*?) \(choose from (.*)\)$"),
        r"\1: got \2; allowed: \3",
    ),  # fmt: skip
    (re.compile(r"^argument (\S+?)(?:/\S+)?: (.*)$"), r"\1: \2"),
)


class ArgParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose refusals are one line on stderr and exit status 2 (no usage block)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        msg = one_line(message)
        for pattern, repl in _ARGPARSE_REWRITES:
            if pattern.match(msg):
                msg = pattern.sub(repl, msg)
                break
        self.exit(ExitCode.USAGE, f"{self.prog}: {msg} (see --help)\n")


_FIELD_ERROR = re.compile(r"^(?P<src>.*?): field '(?P<loc>[^']*)': (?P<msg>.*) \(got (?P<got>.*)\)$")


def config_refusal(exc: ConfigError, flags: dict[str, str] | None = None) -> UsageError:
    """A config loader's error as a refusal naming where the bad value came from: ``flags`` maps the
    fields given on the command line to their flag (``flags_given``); any other field is named with
    its file (``configs/sitl.yaml: clock.mode``)."""
    first = str(exc).splitlines()[0] if str(exc) else ""
    m = _FIELD_ERROR.match(first)
    if m is None:
        return _Plain(one_line(exc))
    loc, src, flags = m["loc"], m["src"], flags or {}
    arg = flags.get(loc) or next(  # a section's own check (loc "start"), a union member ("workers.int")
        (f for k, f in flags.items() if k.startswith(loc + ".") or loc.startswith(k + ".")), None
    )
    if arg is None:
        arg = f"{src}: {loc}" if src.endswith((".yaml", ".yml", ".json")) else loc
    if m["msg"].startswith("unknown key"):
        return UsageError(arg, _Raw(m["got"]), "the fields of this config", why="unknown key")
    allowed = re.sub(r"^(Input should be|Value error,) ", "", m["msg"])
    if loc == "(root)" or len(m["got"]) > 120:  # a whole section as the value: the message says enough
        return _Plain(f"{src if loc == '(root)' else arg}: {allowed}")
    return UsageError(arg, _Raw(m["got"]), allowed)


def flags_given(
    overrides: dict[str, Any], flags: dict[str, str], set_keys: Iterable[str] = ()
) -> dict[str, str]:
    """The ``flags`` (field -> flag) whose field ``overrides`` sets, plus ``--set KEY`` for each set key."""
    out = {k: f for k, f in flags.items() if overrides.get(k) is not None}
    out.update({k: f"--set {k}" for k in set_keys})
    return out


def one_line_argparse() -> None:
    """Make every ``argparse.ArgumentParser`` of this process refuse in one line (a command's own parsers
    included), as :class:`ArgParser` does. Called by :func:`guard`, i.e. only in a command's process."""
    argparse.ArgumentParser.error = ArgParser.error  # type: ignore[method-assign]


def crash_log_dir() -> Path:
    base = os.environ.get("VTOL_CACHE_DIR") or os.path.join(os.path.expanduser("~"), ".cache", "vtol-landing")
    return Path(base) / "crash"


def _write_crash_log(prog: str, argv: Sequence[str]) -> Path | None:
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", prog.replace("python -m ", "")).strip("_") or "command"
    path = crash_log_dir() / f"{name}-{time.strftime('%Y%m%dT%H%M%S')}-{os.getpid()}.log"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"{prog} {' '.join(argv)}\n\n{traceback.format_exc()}")
    except OSError:
        return None
    return path


def guard(prog: str, main: Callable[[list[str]], int | None], argv: Sequence[str] | None = None) -> int:
    """Run ``main(argv)`` and turn what escapes it into an exit status and at most one line on stderr.

    UsageError / ConfigError: 2 and the message. KeyboardInterrupt: 130. Any other exception is a bug:
    its traceback goes to a crash log, one line names the log, status 3.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    one_line_argparse()
    try:
        return int(main(args) or 0)
    except (UsageError, ConfigError) as exc:
        print(f"{prog}: {one_line(exc)}", file=sys.stderr)
        return ExitCode.USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    except BrokenPipeError:  # output piped into head: not an error of ours
        return ExitCode.OK
    except Exception as exc:
        path = _write_crash_log(prog, args)
        where = f"traceback in {path}" if path else "traceback:\n" + traceback.format_exc()
        print(
            f"{prog}: internal error (a bug, not your input): {type(exc).__name__}: {one_line(exc)[:300]}; {where}",
            file=sys.stderr,
        )
        return ExitCode.INFRA


def refuse(prog: str, exc: BaseException) -> int:
    """Print a refusal (one line) and return exit status 2; for mains that catch their own errors."""
    print(f"{prog}: {one_line(exc)}", file=sys.stderr)
    return ExitCode.USAGE
