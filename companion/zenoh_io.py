"""Zenoh session settings shared by everything in the companion: peer mode, one endpoint, no multicast.

The companion connects to the SITL's (or a real camera driver's) peer endpoint and listens only on an
ephemeral loopback port; with multicast scouting off, pairs on one host never discover each other. Zenoh retries the connection in the
background, so opening never fails because the other side is not up yet.
"""

from __future__ import annotations

import json

import zenoh


def session_config(connect_endpoints: list[str], listen_endpoints: list[str] | None = None) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps(connect_endpoints))
    conf.insert_json5("listen/endpoints", json.dumps(listen_endpoints or []))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def open_session(connect_endpoint: str, listen_endpoint: str | None = "tcp/127.0.0.1:0") -> zenoh.Session:
    """Connect to ``connect_endpoint``; also listen on an ephemeral loopback port so that other peers
    of the SITL (ground station, tools) that learn of us by gossip can reach us directly (peers do
    not forward for each other)."""
    if not connect_endpoint or "/" not in connect_endpoint:
        raise ValueError(f"zenoh endpoint must look like 'tcp/127.0.0.1:7447', got {connect_endpoint!r}")
    return zenoh.open(session_config([connect_endpoint], [listen_endpoint] if listen_endpoint else []))
