"""The SITL test harness: start ``python -m sitl`` as a real child process on free ports (tests and
``benchmarks/sitl.py``; not part of the product).

``SitlProcessHandle`` is a context manager: it waits for ``SITL READY`` on stdout and always terminates
(then kills) the child on exit. stderr goes to a log file so a failing test can show it.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A port the OS just handed out (bind to 0): free now, for UDP or TCP."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class SitlPorts:
    offboard: int = field(default_factory=free_port)
    gcs: int = field(default_factory=free_port)
    zenoh: int = field(default_factory=lambda: free_port(socket.SOCK_STREAM))

    @property
    def zenoh_endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.zenoh}"


class SitlProcessHandle:
    def __init__(self, *args: str, ports: SitlPorts | None = None, ready_timeout_s: float = 120.0) -> None:
        self.ports = ports or SitlPorts()
        self.args = [
            sys.executable, "-m", "sitl", "--offboard-port", str(self.ports.offboard), "--gcs-port",
            str(self.ports.gcs), "--zenoh-port", str(self.ports.zenoh), *args,
        ]  # fmt: skip
        self.ready_timeout_s = ready_timeout_s
        self.log_path = Path(tempfile.mkstemp(prefix="sitl-", suffix=".log")[1])
        self.proc: subprocess.Popen | None = None
        self.stdout_lines: list[str] = []

    def __enter__(self) -> SitlProcessHandle:
        env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")
        env.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
        log = self.log_path.open("w")
        self.proc = subprocess.Popen(
            self.args, cwd=REPO_ROOT, env=env, stdout=subprocess.PIPE, stderr=log, text=True
        )
        ready = threading.Event()

        def _read() -> None:
            for line in self.proc.stdout:
                self.stdout_lines.append(line.rstrip())
                if line.strip() == "SITL READY":
                    ready.set()

        threading.Thread(target=_read, daemon=True).start()
        deadline = time.monotonic() + self.ready_timeout_s
        while not ready.wait(0.1):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.__exit__(None, None, None)
                raise RuntimeError(
                    f"SITL did not become ready (rc={self.proc.returncode}):\n{self.log_tail()}"
                )
        return self

    def log_tail(self, n: int = 40) -> str:
        return "\n".join(self.log_path.read_text().splitlines()[-n:])

    def __exit__(self, *_exc) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)


class SimLink:
    """A Zenoh peer connected to a SITL: collects ``sim/truth``, sends ``sim/control`` requests."""

    def __init__(self, endpoint: str, vehicle_id: int = 1) -> None:

        from msgs.keys import Keys
        from msgs.sim import SimTruth
        from msgs.zenoh_session import connect_peer

        self.keys = Keys.for_vehicle(vehicle_id)
        self.session = connect_peer(endpoint, listen=None)
        self.truths: list[SimTruth] = []
        self._lock = threading.Lock()

        def _on_truth(sample) -> None:
            t = SimTruth.decode(sample.payload.to_bytes())
            with self._lock:
                self.truths.append(t)

        self._sub = self.session.declare_subscriber(self.keys.sim_truth, _on_truth)

    def latest(self, timeout_s: float = 5.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if self.truths:
                    return self.truths[-1]
            time.sleep(0.02)
        raise TimeoutError("no sim/truth received")

    def wait_truth(self, pred, timeout_s: float):
        """The first truth after now for which ``pred`` holds, or TimeoutError."""
        with self._lock:
            start = len(self.truths)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                new = self.truths[start:]
                start = len(self.truths)
            for t in new:
                if pred(t):
                    return t
            time.sleep(0.01)
        raise TimeoutError("no sim/truth matched")

    def control(self, request, timeout_s: float = 30.0):
        from msgs.sim import SimControlReply

        for reply in self.session.get(self.keys.sim_control, payload=request.encode(), timeout=timeout_s):
            if reply.ok is not None:
                return SimControlReply.decode(reply.ok.payload.to_bytes())
        raise TimeoutError(f"no reply to {request}")

    def close(self) -> None:
        self.session.close()
