"""Process supervision and the GCS .tlog link, with real child processes and real UDP sockets."""

import os
import socket
import sys
import time

import pytest
from pymavlink import mavutil

from groundstation.procs import Child, ChildError, free_port, free_ports
from groundstation.tlog import GcsLink

PY = sys.executable


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill(0); read its state
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split(")")[-1].split()[0] != "Z"


def test_free_ports_are_distinct_and_bindable():
    ports = free_ports(4)
    assert len(set(ports)) == 4
    for p in ports:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind(("127.0.0.1", p))
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as u:
            u.bind(("127.0.0.1", p))
    assert 1024 <= free_port(socket.SOCK_DGRAM) <= 65535


def test_child_ready_line_log_and_stop(tmp_path):
    code = "import time; print('booting'); time.sleep(0.3); print('SITL READY', flush=True); time.sleep(60)"
    c = Child("sitl", [PY, "-c", code], tmp_path / "sitl.log")
    try:
        t0 = time.monotonic()
        c.wait_ready("SITL READY", timeout_s=20)
        assert time.monotonic() - t0 >= 0.25 and c.alive()
    finally:
        c.stop(grace_s=2.0)
    assert not c.alive()
    assert "booting" in (tmp_path / "sitl.log").read_text()
    assert "signal SIGTERM" in c.exit_reason()


def test_child_that_dies_before_ready_names_its_exit(tmp_path):
    c = Child(
        "companion", [PY, "-c", "import sys; print('model not found'); sys.exit(3)"], tmp_path / "c.log"
    )
    try:
        with pytest.raises(ChildError, match=r"exited with code 3.*model not found"):
            c.wait_ready("READY", timeout_s=20)
    finally:
        c.kill()


def test_child_not_ready_in_time(tmp_path):
    c = Child("slow", [PY, "-c", "import time; time.sleep(60)"], tmp_path / "s.log")
    try:
        with pytest.raises(ChildError, match="not ready after 1 s"):
            c.wait_ready("READY", timeout_s=1.0)
    finally:
        c.kill()


def test_stop_kills_a_child_that_ignores_sigterm_and_its_grandchildren(tmp_path):
    code = (
        "import signal, subprocess, sys, time\n"
        "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
        f"g = subprocess.Popen([{PY!r}, '-c', 'import time; time.sleep(60)'])\n"
        "print('GRANDCHILD', g.pid, flush=True)\n"
        "print('READY', flush=True)\n"
        "time.sleep(60)\n"
    )
    c = Child("stubborn", [PY, "-c", code], tmp_path / "st.log")
    try:
        c.wait_ready("READY", timeout_s=20)
        grandchild = int(next(line for line in c.tail(5) if line.startswith("GRANDCHILD")).split()[1])
        assert _alive(grandchild)
        t0 = time.monotonic()
        c.stop(grace_s=0.5)
        assert 0.4 <= time.monotonic() - t0 < 5.0
    finally:
        c.kill()
    assert not c.alive() and "SIGKILL" in c.exit_reason()
    deadline = time.monotonic() + 5.0
    while _alive(grandchild) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(grandchild)


def test_gcs_link_records_a_readable_tlog(tmp_path):
    gcs = GcsLink(0, tmp_path / "a.tlog")  # binds a port the OS picks: no race with other processes
    port = gcs.port
    assert port > 0
    ap = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
    try:
        for i in range(12):
            ap.mav.heartbeat_send(2, 12, 129, 6 << 16, 4)
            ap.mav.local_position_ned_send(i * 100, 1.0 * i, 2.0, -3.0, 0.0, 0.0, 0.5)
            time.sleep(0.1)
        gcs_hb = ap.recv_match(type="HEARTBEAT", blocking=True, timeout=3.0)
        gcs.rotate(tmp_path / "b.tlog")
        ap.mav.heartbeat_send(2, 12, 129, 6 << 16, 4)
        time.sleep(0.3)
    finally:
        gcs.close()
        ap.close()
    assert gcs_hb is not None and gcs_hb.get_srcSystem() == 255  # the GCS heartbeat reached the autopilot
    log = mavutil.mavlink_connection(str(tmp_path / "a.tlog"))
    msgs = []
    while (m := log.recv_match()) is not None:
        msgs.append(m)
    hbs = [m for m in msgs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
    pos = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]
    assert len(hbs) == 12 and [p.x for p in pos] == [float(i) for i in range(12)]
    stamps = [m._timestamp for m in msgs]
    assert stamps == sorted(stamps) and abs(stamps[0] - time.time()) < 60
    log_b = mavutil.mavlink_connection(str(tmp_path / "b.tlog"))
    assert log_b.recv_match(type="HEARTBEAT") is not None


def test_gcs_link_on_a_taken_port_is_a_clear_os_error():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        with pytest.raises(OSError, match="in use"):
            GcsLink(taken.getsockname()[1])


def test_gcs_framing_keeps_good_packets_and_counts_bad_ones():
    """The recorder frames packets without decoding them: v2 and v1 packets in one datagram come out
    as sent, a corrupted CRC or a truncated packet is dropped and counted."""
    from pymavlink.dialects.v20 import common as mavlink2

    from groundstation.tlog import split_packets

    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav)
    att = mav.attitude_encode(1000, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0).pack(mav)
    mav1 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    mav1.WIRE_PROTOCOL_VERSION = "1.0"
    hb1 = mav1.heartbeat_encode(6, 8, 0, 0, 0).pack(mav1, force_mavlink1=True)
    packets, bad = split_packets(hb + att + hb1)
    assert bad == 0
    assert [m for m, _ in packets] == [0, mavlink2.MAVLINK_MSG_ID_ATTITUDE, 0]
    assert [p for _, p in packets] == [hb, att, hb1]
    corrupt = bytearray(att)
    corrupt[12] ^= 0xFF  # a payload byte: the CRC no longer matches
    packets, bad = split_packets(hb + bytes(corrupt))
    assert [p for _, p in packets] == [hb] and bad == 1
    assert split_packets(att[:-3]) == ([], 1)
    assert split_packets(b"\x00garbage") == ([], 1)
