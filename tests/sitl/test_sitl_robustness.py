"""Robustness at the process edge: 10,000 random and malformed datagrams leave the SITL flying, keeping
its telemetry rate and answering; a busy port or an invalid config is one clear line and exit code != 0."""

import math
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from sitl.mavlink import client as mc
from sitl.mavlink.client import C
from tests.sitl_harness import REPO_ROOT, SimLink, SitlProcessHandle, free_port

N_DATAGRAMS = 10_000


def _fuzz(conn, rng: np.random.Generator) -> list[bytes]:
    """Datagrams of every bad kind, seeded. ``conn.mav`` packs valid frames that we then damage."""
    mav = conn.mav
    nan, huge = float("nan"), 1e30

    def frame(msg) -> bytes:
        return msg.pack(mav)

    valid = [
        frame(
            mav.set_position_target_local_ned_encode(
                0, 1, 1, 1, 2503, 0, 0, 0, nan, nan, nan, 0, 0, 0, nan, 0
            )
        ),
        frame(
            mav.set_position_target_local_ned_encode(
                0, 1, 1, 1, 2552, huge, -huge, huge, 0, 0, 0, 0, 0, 0, 0, 0
            )
        ),
        frame(
            mav.set_position_target_local_ned_encode(
                0, 1, 1, 1, 2503, 0, 0, 0, huge, huge, -huge, 0, 0, 0, math.inf, 0
            )
        ),
        frame(mav.set_position_target_local_ned_encode(0, 1, 1, 99, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 1, 1)),
        frame(mav.command_long_encode(1, 1, C.MAV_CMD_DO_SET_MODE, 0, nan, nan, nan, nan, nan, nan, nan)),
        frame(mav.command_long_encode(1, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, nan, nan, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(1, 1, C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, huge)),
        frame(mav.command_long_encode(1, 1, C.MAV_CMD_REQUEST_MESSAGE, 0, nan, 0, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(77, 1, C.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0)),
        frame(mav.command_long_encode(77, 1, C.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0)),
        frame(mav.param_set_encode(1, 1, b"MPC_XY_VEL_MAX", nan, C.MAV_PARAM_TYPE_REAL32)),
        frame(mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, C.MAV_PARAM_TYPE_REAL32)),
        frame(mav.param_request_read_encode(1, 1, b"", 30000)),
    ]
    out = []
    for i in range(N_DATAGRAMS):
        kind = i % 4
        base = valid[int(rng.integers(len(valid)))]
        if kind == 0:
            out.append(rng.bytes(int(rng.integers(1, 300))))
        elif kind == 1:
            out.append(base[: int(rng.integers(1, len(base)))])  # truncated
        elif kind == 2:
            bad = bytearray(base)
            bad[-1] ^= 0xFF  # bad CRC
            out.append(bytes(bad))
        else:
            out.append(base)  # well-formed but NaN, absurd, wrong sysid, unknown
    return out


def test_fuzzed_datagrams_do_not_disturb_the_autopilot():
    with SitlProcessHandle("--no-camera", "--start-ned", "0", "0", "-20") as h:
        link = SimLink(h.ports.zenoh_endpoint)
        conn = mc.connect(h.ports.offboard)
        target = next(iter(conn.clients))  # the SITL link's source address
        before = link.latest()
        datagrams = _fuzz(conn, np.random.default_rng(7))
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

        def blast() -> None:
            for k, d in enumerate(datagrams):
                sock.sendto(d, target)
                if k % 200 == 199:
                    time.sleep(0.1)  # ~2,000 datagrams/s for 5 s

        sender = threading.Thread(target=blast)
        t0 = time.monotonic()
        sender.start()
        n_pos = 0
        while sender.is_alive():
            if mc.recv(conn, "LOCAL_POSITION_NED", 0.2) is not None:
                n_pos += 1
        rate_hz = n_pos / (time.monotonic() - t0)
        sender.join()
        sock.close()
        ack = mc.command(conn, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack is not None and ack.result == C.MAV_RESULT_ACCEPTED
        after = link.wait_truth(lambda t: t.t_s > before.t_s + 3.0, 10.0)
        assert h.proc.poll() is None
        assert after.armed and after.mode == "hold"
        assert math.dist(before.pos_ned_m, after.pos_ned_m) < 2.0
        assert rate_hz >= 20.0, rate_hz  # configured 30 Hz
        conn.close()
        link.close()
    log = h.log_path.read_text()
    stats_lines = [line for line in log.splitlines() if "stats t=" in line]
    assert stats_lines and "malformed" in stats_lines[-1] and "wrong_sysid" in stats_lines[-1], log[-2000:]
    assert "setpoints_rejected" in stats_lines[-1]


def _run_sitl(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl", *args], cwd=REPO_ROOT, capture_output=True,
                          text=True, timeout=timeout_s)  # fmt: skip


def test_busy_port_is_one_clear_error():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        r = _run_sitl("--no-camera", "--zenoh-port", str(port), "--offboard-port", str(free_port()),
                      "--gcs-port", str(free_port()))  # fmt: skip
    assert r.returncode == 2  # refused before anything is opened (docs/cli.md)
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("python -m sitl: --zenoh-port: got") and str(port) in err[0], (
        r.stderr
    )


def test_busy_udp_port_is_one_clear_error(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        cfg = tmp_path / "sitl.yaml"
        cfg.write_text(f"mavlink:\n  local_offboard_port: {port}\n")
        r = _run_sitl("--config", str(cfg), "--no-camera", "--zenoh-port", str(free_port(socket.SOCK_STREAM)))
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and "mavlink.local_offboard_port" in err[0] and "already in use" in err[0], r.stderr


@pytest.mark.parametrize(
    ("yaml_text", "args", "field"),
    [
        ("clock:\n  mode: warp\n", (), "clock.mode"),
        ("mavlink:\n  bogus: 1\n", (), "mavlink.bogus"),
        ("", ("--set", "MPC_XY_VEL_MAX=999"), "MPC_XY_VEL_MAX"),
        ("", ("--start-ned", "0", "0", "5"), "start_ned_m"),
    ],
)
def test_invalid_config_names_the_field(tmp_path, yaml_text, args, field):
    cfg = tmp_path / "sitl.yaml"
    cfg.write_text(yaml_text)
    r = _run_sitl("--config", str(cfg), "--no-camera", *args, timeout_s=30.0)
    assert r.returncode == 2
    assert r.stderr.startswith("python -m sitl: ") and field in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
