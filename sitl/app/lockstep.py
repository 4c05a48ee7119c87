"""The simulator's side of the lockstep handshake (contract in msgs/lockstep.py).

``LockstepGate`` collects FrameAcks (Zenoh thread) and offboard setpoints (MAVLink thread); the sim loop,
holding the physics at t_k after publishing frame k, calls ``wait(k, deadline)``: it returns once the ack
for seq k has come *and* the newest setpoint equals the ack's echo, or at the deadline (a dropped frame),
or as soon as a sim-control request is queued (served before the physics steps on).
MAVSDK re-sends the current setpoint on its own wall clock with identical values, so re-sends change
nothing; a setpoint left over from frame k-1 does not match the echo for k and is never taken for fresh.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from msgs.lockstep import FrameAck
from sitl.autopilot import OffboardSetpoint, SetpointKind


@dataclass(frozen=True)
class GateResult:
    ack: FrameAck | None  # None: no ack before the deadline (dropped frame)
    setpoint: OffboardSetpoint | None  # the setpoint to latch for [t_k, t_k+1), None for "none sent"
    matched: bool  # the setpoint equals the ack's echo (False also when the wait expired)
    released: bool = False  # let go unacknowledged for a sim-control request (served before the next step)


def setpoint_matches(ack: FrameAck, sp: OffboardSetpoint) -> bool:
    if ack.vel_ned_m_s is None:
        return True
    if ack.body_frame != (sp.kind is SetpointKind.VEL_BODY) or sp.kind is SetpointKind.POS_NED:
        return False
    return ack.matches_setpoint(sp.vec, sp.yaw_rad, sp.yaw_rate_rad_s)


class LockstepGate:
    def __init__(self, control_pending: Callable[[], bool] | None = None) -> None:
        """``control_pending``: whether a sim-control request is queued (the queue itself, so that a
        request served before its notification arrives does not release the next frame)."""
        self.control_pending = control_pending
        self._cond = threading.Condition()
        self._acks: dict[int, FrameAck] = {}
        self._newest: OffboardSetpoint | None = None
        self.dropped_frames = 0
        self.acked_frames = 0
        self.interrupted = False  # set on shutdown: a held frame must not delay the exit
        self.released_for_control = 0

    def interrupt(self) -> None:
        """End any wait now (safe from a signal handler: a plain flag, polled every 0.1 s)."""
        self.interrupted = True

    def control_arrived(self) -> None:
        """A sim-control request was queued: a held frame lets go, so that the request is served now
        rather than after the ack timeout (a ground station pausing a SITL whose companion is gone)."""
        with self._cond:
            self._cond.notify_all()

    def push_ack(self, ack: FrameAck) -> None:
        with self._cond:
            self._acks[ack.seq] = ack
            if len(self._acks) > 64:  # acks for frames long gone (a companion that restarted)
                for seq in sorted(self._acks)[:-64]:
                    del self._acks[seq]
            self._cond.notify_all()

    def push_setpoint(self, sp: OffboardSetpoint) -> None:
        with self._cond:
            self._newest = sp
            self._cond.notify_all()

    def newest_setpoint(self) -> OffboardSetpoint | None:
        with self._cond:
            return self._newest

    def wait(self, seq: int, timeout_s: float) -> GateResult:
        """Block until frame ``seq`` is acknowledged with a matching setpoint, or ``timeout_s`` (wall)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                ack = self._acks.get(seq)
                if ack is not None:
                    if ack.setpoint_seq is None:
                        return self._done(seq, ack, None, True)
                    if self._newest is not None and setpoint_matches(ack, self._newest):
                        return self._done(seq, ack, self._newest, True)
                left = deadline - time.monotonic()
                if self.interrupted:
                    return GateResult(ack, None, False)
                if self.control_pending is not None and self.control_pending():
                    self.released_for_control += 1
                    return GateResult(ack, None, False, released=True)
                if left <= 0:
                    self.dropped_frames += 1
                    return GateResult(ack, self._newest, False)
                self._cond.wait(min(left, 0.1))

    def _done(self, seq: int, ack: FrameAck, sp: OffboardSetpoint | None, matched: bool) -> GateResult:
        self.acked_frames += 1
        for old in [s for s in self._acks if s <= seq]:
            del self._acks[old]
        return GateResult(ack, sp, matched)
