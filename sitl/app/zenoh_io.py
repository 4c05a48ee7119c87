"""The SITL's Zenoh edge: a peer session listening on its port, truth/camera publishers, the sim-control
queryable (queued, and served by the sim loop, so a long reset never blocks Zenoh's threads) and the FrameAck
subscriber feeding the lockstep gate."""

from __future__ import annotations

import logging
import queue
from collections.abc import Callable

import zenoh

from msgs.errors import MessageError
from msgs.keys import Keys
from msgs.lockstep import FrameAck
from msgs.sim import SimControlReply, SimControlRequest
from msgs.zenoh_session import open_peer

log = logging.getLogger(__name__)


class SitlZenoh:
    def __init__(
        self, keys: Keys, listen_endpoint: str, connect: list[str], on_ack: Callable[[FrameAck], None]
    ) -> None:
        self.keys = keys
        self.session = open_peer([listen_endpoint], connect)  # ZenohError names the endpoint
        self._truth = self.session.declare_publisher(keys.sim_truth)
        self._camera = self.session.declare_publisher(
            keys.camera_image, congestion_control=zenoh.CongestionControl.DROP, express=True
        )
        self._pending: queue.SimpleQueue[zenoh.Query] = queue.SimpleQueue()
        self.on_control: Callable[[], None] | None = None  # told at once (a held lockstep frame lets go)

        def _query(q: zenoh.Query) -> None:
            self._pending.put(q)
            if self.on_control is not None:
                self.on_control()

        self._control = self.session.declare_queryable(keys.sim_control, _query)
        self.bad_acks = 0

        def _ack(sample: zenoh.Sample) -> None:
            try:
                on_ack(FrameAck.decode(sample.payload.to_bytes()))
            except MessageError as exc:
                self.bad_acks += 1
                log.warning("ignored a bad frame ack: %s", exc)

        self._ack_sub = self.session.declare_subscriber(keys.sim_frame_ack, _ack)

    def publish_truth(self, payload: bytes) -> None:
        self._truth.put(payload)

    def publish_frame(self, payload: bytes, header_json: bytes) -> None:
        self._camera.put(payload, attachment=header_json)

    def control_pending(self) -> bool:
        return not self._pending.empty()

    def poll_control(self) -> tuple[zenoh.Query, SimControlRequest | None, str | None] | None:
        """The next pending control query with its decoded request (or the decode error), or None."""
        try:
            q = self._pending.get_nowait()
        except queue.Empty:
            return None
        raw = q.payload.to_bytes() if q.payload is not None else b""
        try:
            return q, SimControlRequest.decode(raw), None
        except MessageError as exc:
            return q, None, str(exc)

    @staticmethod
    def reply(query: zenoh.Query, reply: SimControlReply) -> None:
        try:
            query.reply(query.key_expr, reply.encode())
        finally:
            query.drop()

    def close(self) -> None:
        self.session.close()
