"""The one Zenoh session setup: explicit endpoints only, refusals that name the endpoint, and two peers
on loopback that find each other through one of them."""

import socket
import threading

import pytest

from msgs.zenoh_session import ZenohError, check_endpoints, connect_peer, open_peer, peer_config


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_peer_config_is_peer_mode_without_multicast_on_exactly_the_endpoints():
    conf = peer_config(["tcp/127.0.0.1:7447"], ["tcp/127.0.0.1:7448"])
    text = str(conf)
    assert '"peer"' in text and "tcp/127.0.0.1:7447" in text and "tcp/127.0.0.1:7448" in text
    assert conf.get_json("scouting/multicast/enabled") == "false"
    assert conf.get_json("listen/endpoints") == '["tcp/127.0.0.1:7447"]'


@pytest.mark.parametrize("bad", ["127.0.0.1:7447", "tcp:127.0.0.1:7447", ""])
def test_a_malformed_endpoint_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="must look like 'tcp/127.0.0.1:7447'"):
        check_endpoints([bad], "connect")
    with pytest.raises(TypeError, match="list of strings"):
        check_endpoints("tcp/127.0.0.1:7447", "listen")


def test_a_port_in_use_is_a_zenoh_error_naming_it():
    port = _free_port()
    first = open_peer(listen=[f"tcp/127.0.0.1:{port}"])
    try:
        with pytest.raises(ZenohError, match=str(port)):
            open_peer(listen=[f"tcp/127.0.0.1:{port}"])
    finally:
        first.close()


def test_a_connecting_peer_receives_what_the_listening_peer_publishes():
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    got, done = [], threading.Event()
    with open_peer(listen=[endpoint]) as server, connect_peer(endpoint) as client:
        client.declare_subscriber(
            "test/zenoh_session", lambda s: (got.append(s.payload.to_bytes()), done.set())
        )
        pub = server.declare_publisher("test/zenoh_session")
        for _ in range(50):  # the subscription reaches the server a little after the connection
            pub.put(b"hello")
            if done.wait(0.1):
                break
    assert got and got[0] == b"hello"
