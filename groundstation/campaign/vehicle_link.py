"""The ground station's Zenoh side for one vehicle: sim control, truth, companion command and status.

One peer session per vehicle, connected to that SITL's listening endpoint, multicast scouting off
(the companion is reached through gossip over the same peer). Truth samples are queued in order
for the trial monitor; companion status keeps the latest value and, while a probe runs, a list.
"""

from __future__ import annotations

import logging
import queue
import threading

import zenoh

from msgs import (
    CompanionCommand,
    CompanionStatus,
    Keys,
    MessageError,
    SimControlReply,
    SimControlRequest,
    SimTruth,
)
from msgs.companion import CompanionOp
from msgs.zenoh_session import connect_peer

log = logging.getLogger(__name__)


class LinkError(RuntimeError):
    """A query got no reply, or a reply that does not decode."""


class VehicleLink:
    def __init__(self, keys: Keys, connect: str, timeout_s: float):
        self.keys = keys
        self.timeout_s = timeout_s
        self.truth: queue.Queue[SimTruth] = queue.Queue()
        self._lock = threading.Lock()
        self._status: CompanionStatus | None = None
        self._status_log: list[CompanionStatus] | None = None
        self.bad_samples = 0
        self._session = connect_peer(connect)
        self._subs = [
            self._session.declare_subscriber(keys.sim_truth, self._on_truth),
            self._session.declare_subscriber(keys.companion_status, self._on_status),
        ]

    def _on_truth(self, sample: zenoh.Sample) -> None:
        try:
            self.truth.put(SimTruth.decode(sample.payload.to_bytes()))
        except MessageError as exc:
            self.bad_samples += 1
            log.warning("%s: %s", self.keys.sim_truth, exc)

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            st = CompanionStatus.decode(sample.payload.to_bytes())
        except MessageError as exc:
            self.bad_samples += 1
            log.warning("%s: %s", self.keys.companion_status, exc)
            return
        with self._lock:
            self._status = st
            if self._status_log is not None:
                self._status_log.append(st)

    @property
    def session(self) -> zenoh.Session:
        """The peer session (recordings subscribe on it while a trial runs)."""
        return self._session

    @property
    def status(self) -> CompanionStatus | None:
        with self._lock:
            return self._status

    def clear_status(self) -> None:
        with self._lock:
            self._status = None

    def start_status_log(self) -> None:
        with self._lock:
            self._status_log = []

    def take_status_log(self) -> list[CompanionStatus]:
        with self._lock:
            out, self._status_log = self._status_log or [], None
            return out

    def drain_truth(self) -> None:
        while True:
            try:
                self.truth.get_nowait()
            except queue.Empty:
                return

    def _query(self, key: str, payload: bytes) -> SimControlReply:
        for reply in self._session.get(key, payload=payload, timeout=self.timeout_s):
            if reply.ok is None:
                raise LinkError(f"{key}: error reply {reply.err.payload.to_bytes()[:200]!r}")
            try:
                return SimControlReply.decode(reply.ok.payload.to_bytes())
            except MessageError as exc:
                raise LinkError(f"{key}: {exc}") from None
        raise LinkError(f"{key}: no reply within {self.timeout_s:.1f} s")

    def sim_control(self, req: SimControlRequest) -> SimControlReply:
        return self._query(self.keys.sim_control, req.encode())

    def companion_command(self, op: CompanionOp) -> SimControlReply:
        return self._query(self.keys.companion_command, CompanionCommand(op).encode())

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self._session.close()
