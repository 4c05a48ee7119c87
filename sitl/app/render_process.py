"""The camera renderer in a child process, so rendering never holds the simulator's GIL.

A thread-based renderer still stalls the 200 Hz loop for tens of milliseconds (numpy/OpenCV work that
keeps the GIL), so the SITL runs the renderer (interface 2, ``sitl.camera.Camera``) in a ``spawn``ed
child (no fork after JAX started its threads) and talks to it over a pipe: a pose in, the encoded frame,
its header and the true pad box out. Raw ``bgr8`` frames (what lockstep campaigns send) travel through a
shared-memory buffer instead, so only the header is pickled. Publishing stays in the parent (one Zenoh
session per process).
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import signal
import time
from dataclasses import dataclass
from multiprocessing import shared_memory
from pathlib import Path

from msgs.profiling import StageClock, name_os_thread

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RenderSpec:
    camera_config: str | None
    world_config: str | None
    condition: str
    seed: int


RENDER_NICENESS = 5  # on a busy machine the 200 Hz physics, not the renderer, gets the CPU first


def _serve(conn, spec: RenderSpec) -> None:
    # The parent owns this child's lifetime (a "stop", or EOF when the parent is gone): a SIGTERM sent
    # to the SITL's process group must not end it before the parent has asked for its stage figures.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    name_os_thread("sitl-render")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with contextlib.suppress(OSError):
        os.nice(RENDER_NICENESS)
    import cv2

    from sitl.camera import Camera

    cv2.setNumThreads(1)
    try:
        cam = Camera.from_config(
            spec.camera_config, spec.world_config, condition=spec.condition, seed=spec.seed
        )
    except Exception as exc:  # reported to the parent, which turns it into a one-line launch error
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    stages = StageClock()
    shm = _frame_buffer(cam) if cam.cfg.encoding == "bgr8" else None
    try:
        conn.send(("ready", {"rate_hz": cam.rate_hz, "pad_ned_m": [float(x) for x in cam.pad_ned_m],
                             "startup_cpu_s": time.process_time(), "frame_buffer": shm.name if shm else None}))  # fmt: skip
        _loop(conn, cam, stages, shm)
    finally:
        if shm is not None:
            shm.close()
            with contextlib.suppress(FileNotFoundError):
                shm.unlink()


SHM_PREFIX = "vtol_cam_"  # + the renderer's pid: raw frames for its SITL, one frame at a time


def _frame_buffer(cam) -> shared_memory.SharedMemory:
    """A shared buffer for one raw frame (the SITL reads it before asking for the next), after removing
    any left by renderers that were killed (their pid is gone)."""
    for stale in Path("/dev/shm").glob(f"{SHM_PREFIX}*") if Path("/dev/shm").is_dir() else ():
        pid = stale.name[len(SHM_PREFIX) :]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            with contextlib.suppress(OSError):
                stale.unlink()
    size = cam.cfg.width_px * cam.cfg.height_px * 3
    return shared_memory.SharedMemory(name=f"{SHM_PREFIX}{os.getpid()}", create=True, size=size)


def _loop(conn, cam, stages: StageClock, shm: shared_memory.SharedMemory | None) -> None:
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        op = msg[0]
        try:
            if op == "stop":
                return
            if op == "condition":
                cam.set_condition(msg[1], msg[2])
                conn.send(("ok", None))
            elif op == "render":
                _, seq, t_s, scene_t_s, pos, quat, vel, omega = msg
                with stages.stage("render"):
                    frame = cam.render(pos, quat, vel, omega, scene_t_s)
                with stages.stage("encode"):
                    payload, header = cam.encode(frame, seq, int(round(t_s * 1e6)))
                with stages.stage("send"):
                    if shm is not None:  # raw pixels through shared memory, only the header through the pipe
                        shm.buf[: len(payload)] = payload
                        conn.send(("frame_shm", (len(payload), header.encode(), frame.pad_box_px)))
                    else:
                        conn.send(("frame", (payload, header.encode(), frame.pad_box_px)))
            elif op == "stats":
                conn.send(("ok", stages.snapshot()))
        except Exception as exc:  # a bad request must not kill the renderer; the parent logs it
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


class RenderProcess:
    """Parent-side handle: ``render(...)`` and ``set_condition(...)`` block on the child's answer."""

    def __init__(self, spec: RenderSpec, start_timeout_s: float = 120.0) -> None:
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, spec), name="sitl-camera", daemon=True)
        self._proc.start()
        child.close()
        self._start_timeout_s = start_timeout_s
        self.rate_hz = 0.0
        self.pad_ned_m = (0.0, 0.0, 0.0)
        self._shm: shared_memory.SharedMemory | None = None

    def wait_ready(self) -> RenderProcess:
        """Block until the child has built its world (start it early, wait late: both take seconds)."""
        try:
            if not self._conn.poll(self._start_timeout_s):
                raise RuntimeError("camera renderer did not start")
            kind, info = self._conn.recv()
        except EOFError:
            self.close()
            raise RuntimeError("camera renderer exited while starting") from None
        except RuntimeError:
            self.close()
            raise
        if kind != "ready":
            self.close()
            raise ValueError(info)
        self.rate_hz = float(info["rate_hz"])
        self.startup_cpu_s = float(info.get("startup_cpu_s", 0.0))
        self.pad_ned_m = tuple(info["pad_ned_m"])
        if info.get("frame_buffer"):
            # the child owns and removes it; a spawned child shares this process's resource tracker, so
            # the attach's registration is the child's own (unregistering it here made the child's unlink
            # a KeyError traceback in the tracker), and a killed child's buffer is removed at exit
            self._shm = shared_memory.SharedMemory(name=info["frame_buffer"])
        return self

    def _ask(self, msg: tuple):
        self._conn.send(msg)
        kind, value = self._conn.recv()
        if kind == "error":
            raise ValueError(value)
        if kind == "frame_shm":  # read the pixels now: the child writes the next frame over them
            n, header, box = value
            assert self._shm is not None
            return bytes(self._shm.buf[:n]), header, box
        return value

    def set_condition(self, name: str, seed: int) -> None:
        self._ask(("condition", name, int(seed)))

    def stages(self) -> dict[str, dict[str, float]]:
        """The child's CPU per stage (render, encode, send) since it started, and its start-up CPU."""
        return {**self._ask(("stats",)), "startup": {"cpu_s": self.startup_cpu_s, "calls": 1}}

    def render_encode(
        self, seq: int, t_s: float, scene_t_s: float, pos, quat, vel, omega
    ) -> tuple[bytes, bytes, tuple | None]:
        """(payload, header JSON stamped ``t_s``, pad box or None) of the frame at this pose."""
        return self._ask(("render", seq, t_s, scene_t_s, list(map(float, pos)), list(map(float, quat)),
                          list(map(float, vel)), list(map(float, omega))))  # fmt: skip

    def close(self) -> None:
        if self._shm is not None:
            self._shm.close()
            self._shm = None
        with contextlib.suppress(OSError):
            self._conn.send(("stop",))
        self._proc.join(timeout=3.0)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=3.0)
