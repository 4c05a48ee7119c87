"""The one Zenoh session setup every process, test and benchmark of the project uses.

Every session is a peer with multicast scouting off and explicit endpoints only (DESIGN.md: loopback
unless told otherwise), so pairs of processes on one host never discover each other by accident:

- the SITL (or a camera server) listens on its port: ``open_peer(listen=["tcp/127.0.0.1:7447"])``;
- everything else connects to it and also listens on an ephemeral loopback port,
  ``connect_peer("tcp/127.0.0.1:7447")``, so that other peers that learn of it by gossip can reach it
  directly (peers do not forward for each other).

Zenoh retries a connection in the background, so connecting never fails because the other side is
not up yet; a listen endpoint that cannot be bound (port in use) is a :class:`ZenohError` naming it.
This is the one module of ``msgs`` that imports ``zenoh``, and only when a session is opened.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import zenoh

EPHEMERAL_LOOPBACK = "tcp/127.0.0.1:0"
_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|unixsock-stream)/\S+$")


class ZenohError(RuntimeError):
    """The session could not be opened (a port in use, a bad endpoint); the message names the endpoints."""


def check_endpoints(endpoints: Sequence[str], what: str) -> list[str]:
    """``endpoints`` as a list, each of the form ``proto/address`` (``tcp/127.0.0.1:7447``)."""
    if isinstance(endpoints, str):
        raise TypeError(f"zenoh {what} endpoints must be a list of strings, got the string {endpoints!r}")
    out = [str(e) for e in endpoints]
    for e in out:
        if not _ENDPOINT.match(e):
            raise ValueError(f"zenoh {what} endpoint must look like 'tcp/127.0.0.1:7447', got {e!r}")
    return out


def peer_config(listen: Sequence[str] = (), connect: Sequence[str] = ()) -> zenoh.Config:
    """Peer mode, multicast scouting off, exactly these listen and connect endpoints."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(check_endpoints(listen, "listen")))
    conf.insert_json5("connect/endpoints", json.dumps(check_endpoints(connect, "connect")))
    return conf


def open_peer(listen: Sequence[str] = (), connect: Sequence[str] = ()) -> zenoh.Session:
    """A peer session on these endpoints (see :func:`peer_config`)."""
    import zenoh

    conf = peer_config(listen, connect)
    try:
        return zenoh.open(conf)
    except zenoh.ZError as exc:
        raise ZenohError(f"Zenoh: cannot open a session listening on {list(listen)} ({exc})") from None


def connect_peer(endpoint: str, listen: str | None = EPHEMERAL_LOOPBACK) -> zenoh.Session:
    """Connect to ``endpoint`` (the SITL's or a camera driver's peer) and listen on ``listen`` (an
    ephemeral loopback port by default; None: nowhere)."""
    return open_peer([listen] if listen else [], [endpoint])
