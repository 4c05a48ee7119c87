"""Child-process supervision for the ground station: free ports, start, wait ready, stop, kill.

Children run in their own session (so a terminal Ctrl-C reaches only the ground station, which then
stops them in order) and get ``PR_SET_PDEATHSIG = SIGKILL`` on Linux, so they die with the thread that
started them even if the ground station is killed outright. Their stdout and stderr go to a log file;
``wait_ready`` scans stdout for a readiness line (the SITL prints ``SITL READY``).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from msgs.profiling import name_os_thread

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1


class ChildError(RuntimeError):
    """A child did not start, did not become ready, or exited."""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port on 127.0.0.1 that the OS reports free right now (TCP by default, UDP with SOCK_DGRAM)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_ports(n: int) -> list[int]:
    """``n`` distinct ports free for both TCP and UDP at the time of asking."""
    ports: list[int] = []
    while len(ports) < n:
        p = free_port(socket.SOCK_STREAM)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u:
            try:
                u.bind(("127.0.0.1", p))
            except OSError:
                continue
        if p not in ports:
            ports.append(p)
    return ports


def _child_setup() -> None:  # runs in the child between fork and exec
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


class Child:
    """One supervised child process with its output teed to ``log_path``."""

    def __init__(
        self, name: str, argv: Sequence[str], log_path: str | Path, env: dict[str, str] | None = None
    ):
        self.name = name
        self.argv = list(argv)
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._lines: list[str] = []
        self._cond = threading.Condition()
        full_env = {**os.environ, "PYTHONUNBUFFERED": "1", **(env or {})}
        self._log = self.log_path.open("a", buffering=1)
        self._log.write(f"# {time.strftime('%H:%M:%S')} start: {' '.join(self.argv)}\n")
        try:
            self.proc = subprocess.Popen(
                self.argv,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                env=full_env,
                start_new_session=True,
                preexec_fn=_child_setup,
                text=True,
                bufsize=1,
            )
        except OSError as exc:
            self._log.close()
            raise ChildError(f"{name}: cannot start {self.argv[0]!r}: {exc}") from None
        self._reader = threading.Thread(target=self._pump, name=f"{name}-out", daemon=True)
        self._reader.start()
        log.info("%s started (pid %d), log %s", name, self.proc.pid, self.log_path)

    def _pump(self) -> None:
        name_os_thread("gs-pump")
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with contextlib.suppress(ValueError):  # the log is closed only after this thread ends
                self._log.write(line)
            with self._cond:
                self._lines.append(line.rstrip("\n"))
                del self._lines[:-200]
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def exit_reason(self) -> str:
        """A one-line description of how the child ended, with its last output line."""
        rc = self.proc.poll()
        if rc is None:
            return f"{self.name} is running"
        how = f"killed by signal {signal.Signals(-rc).name}" if rc < 0 else f"exited with code {rc}"
        tail = self.tail(1)
        return f"{self.name} {how}" + (f" (last output: {tail[0][:200]})" if tail else "")

    def tail(self, n: int = 5) -> list[str]:
        with self._cond:
            return self._lines[-n:]

    def wait_ready(self, ready: str | Callable[[], bool], timeout_s: float) -> None:
        """Block until a stdout line equals ``ready`` (or the predicate holds); ChildError otherwise."""
        deadline = time.monotonic() + timeout_s
        seen = 0
        while True:
            with self._cond:
                if isinstance(ready, str):
                    if any(line.strip() == ready for line in self._lines[seen:]):
                        return
                    seen = len(self._lines)
                elif ready():
                    return
                if not self.alive():
                    raise ChildError(f"{self.exit_reason()} before it was ready; log: {self.log_path}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise ChildError(f"{self.name} not ready after {timeout_s:.0f} s; log: {self.log_path}")
                self._cond.wait(min(left, 0.1))

    def stop(self, grace_s: float = 5.0) -> None:
        """SIGTERM to the child's process group, SIGKILL after ``grace_s``; idempotent."""
        if self.alive():
            self._signal(signal.SIGTERM)
            try:
                self.proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                log.warning("%s had not exited %.1f s after SIGTERM: killing", self.name, grace_s)
        self.kill()

    def kill(self) -> None:
        """SIGKILL the whole process group (the child and anything it started), then reap."""
        self._signal(signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(5.0)
        self._reader.join(2.0)
        with contextlib.suppress(ValueError):
            self._log.close()

    def _signal(self, sig: signal.Signals) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self.proc.pid, sig)
