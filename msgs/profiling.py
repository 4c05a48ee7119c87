"""CPU accounting for the per-frame cost budget (``benchmarks/campaign.py``).

Two cheap tools every process uses, so that a campaign's CPU can be split into stages from outside:

- ``name_os_thread(name)`` gives the calling thread a kernel name (``/proc/<pid>/task/<tid>/comm``,
  15 characters), so a sampler reading ``/proc`` tells the SITL's loop from its MAVLink receiver, the
  companion's vision worker from MAVSDK's threads. Threads created afterwards by native libraries
  inherit the creator's name, which is how MAVSDK's threads are labelled. Linux only; elsewhere a no-op.
- ``StageClock`` sums the calling thread's CPU time (``time.thread_time_ns``) per named stage, for the
  splits that one thread does in turn (physics then autopilot in the SITL loop, decode then detect in
  the vision worker). ``snapshot()`` goes into each process's stats JSON.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

_PR_SET_NAME = 15
_libc = None
if sys.platform.startswith("linux"):
    try:
        _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:  # pragma: no cover - a libc without prctl: names stay as they are
        _libc = None


def name_os_thread(name: str | None = None) -> None:
    """Set the kernel name of the calling thread (default: its ``threading`` name), cut to 15 bytes."""
    if _libc is None:
        return
    raw = (name or threading.current_thread().name).encode("ascii", "replace")[:15]
    _libc.prctl(_PR_SET_NAME, ctypes.c_char_p(raw), 0, 0, 0)


class StageClock:
    """Thread-CPU seconds and call counts per stage. Each stage must be timed on one thread at a time
    (the counters are plain dict updates, made atomic enough by the GIL for adds of whole values)."""

    def __init__(self) -> None:
        self.cpu_ns: dict[str, int] = {}
        self.calls: dict[str, int] = {}

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        t0 = time.thread_time_ns()
        try:
            yield
        finally:
            self.add(name, time.thread_time_ns() - t0)

    def add(self, name: str, cpu_ns: int, calls: int = 1) -> None:
        self.cpu_ns[name] = self.cpu_ns.get(name, 0) + cpu_ns
        self.calls[name] = self.calls.get(name, 0) + calls

    def snapshot(self) -> dict[str, dict[str, float]]:
        return {k: {"cpu_s": v * 1e-9, "calls": self.calls.get(k, 0)} for k, v in sorted(self.cpu_ns.items())}

    def merge(self, other: dict[str, dict[str, float]], prefix: str = "") -> None:
        """Add a ``snapshot()`` from elsewhere (another process's stages)."""
        for k, v in other.items():
            self.add(prefix + k, int(round(float(v["cpu_s"]) * 1e9)), int(v.get("calls", 0)))


def process_tree(root_pid: int) -> list[int]:
    """``root_pid`` and all its descendants, from ``/proc`` (Linux; just the root elsewhere)."""
    kids: dict[int, list[int]] = {}
    proc = Path("/proc")
    if proc.is_dir():
        for d in proc.iterdir():
            if d.name.isdigit():
                try:
                    ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                except (OSError, IndexError, ValueError):
                    continue
                kids.setdefault(ppid, []).append(int(d.name))
    out, i = [root_pid], 0
    while i < len(out):
        out += kids.get(out[i], [])
        i += 1
    return out
