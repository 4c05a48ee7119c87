"""Lockstep with a scripted companion (pymavlink + Zenoh): the SITL holds at every frame until the
FrameAck, sends the telemetry for t_k before frame k, latches the acknowledged setpoint, and the same
seed gives the same flight to the bit."""

import json
import threading
import time
from pathlib import Path

import pytest

from msgs import CameraFrame, FrameAck
from sitl.mavlink import client as mc
from sitl.mavlink.client import C
from tests.sitl_harness import SimLink, SitlProcessHandle

N_FRAMES = 50
ORDERED = ("LOCAL_POSITION_NED", "DISTANCE_SENSOR", "ATTITUDE_QUATERNION")


def _command_for(seq: int) -> tuple[float, float, float]:
    return (1.5, 0.0, 0.0) if 5 <= seq < 30 else (0.0, 0.5, 0.0)


class ScriptedCompanion:
    """Acts on each frame inside the Zenoh callback: reads the telemetry that came before it, sends the
    setpoint for this frame (twice: a re-send must change nothing), enters offboard at frame 2 (waiting
    for its COMMAND_ACK), then acknowledges the frame with the setpoint's echo."""

    def __init__(self, link: SimLink, conn) -> None:
        self.link, self.conn = link, conn
        self.last_pos_ms = -1
        self.stamps_us: list[int] = []
        self.seqs: list[int] = []
        self.order: list[tuple[str, int]] = []
        self.attitude_last: list[bool] = []
        self.telemetry_before_frame: list[bool] = []
        self.errors: list[str] = []
        self.done = threading.Event()

    def _drain(self) -> None:
        while (m := self.conn.recv_match(blocking=False)) is not None:
            if m.get_type() in ORDERED:
                self.order.append((m.get_type(), m.time_boot_ms))
            if m.get_type() == "LOCAL_POSITION_NED":
                self.last_pos_ms = max(self.last_pos_ms, m.time_boot_ms)

    def attitude_came_last(self, stamp_ms: int) -> bool:
        """The frame's ATTITUDE_QUATERNION came after its range and position (the companion's marker)."""
        last = {name: i for i, (name, ms) in enumerate(self.order) if ms == stamp_ms}
        return all(last.get(n, -1) < last.get("ATTITUDE_QUATERNION", -1) for n in ORDERED[:-1])

    def on_frame(self, sample) -> None:
        try:
            hdr = CameraFrame.from_wire(sample.payload.to_bytes(), sample.attachment.to_bytes()).header
            if hdr.seq == 0 or self.done.is_set():
                return  # frame 0 is published before READY, outside the handshake
            self._drain()
            self.stamps_us.append(hdr.stamp_us)
            self.seqs.append(hdr.seq)
            self.telemetry_before_frame.append(self.last_pos_ms >= hdr.stamp_us // 1000)
            self.attitude_last.append(self.attitude_came_last(hdr.stamp_us // 1000))
            vel = _command_for(hdr.seq)
            for _ in range(2):
                mc.velocity_setpoint(self.conn, *vel)
            if hdr.seq == 2:
                ack = mc.set_mode(self.conn, 6)
                if ack is None or ack.result != C.MAV_RESULT_ACCEPTED:
                    self.errors.append(f"offboard refused at frame 2: {ack}")
            ack = FrameAck(hdr.seq, hdr.stamp_us, setpoint_seq=hdr.seq, vel_ned_m_s=vel, yaw_deg=0.0)
            self.link.session.put(self.link.keys.sim_frame_ack, ack.encode())
            if len(self.stamps_us) >= N_FRAMES:
                self.done.set()
        except Exception as exc:  # surfaced by the test, not lost in Zenoh's thread
            self.errors.append(repr(exc))
            self.done.set()


def _fly_scripted(seed: str, tmp: Path) -> dict:
    # a long ack timeout: on a loaded test machine a slow client must not turn into dropped frames
    cfg = tmp / f"sitl-{seed}.yaml"
    cfg.write_text("clock:\n  ack_timeout_s: 20.0\n")
    stats = tmp / f"stats-{seed}.json"
    args = ("--config", str(cfg), "--clock", "lockstep", "--start-ned", "0", "0", "-30", "--seed", seed)
    with SitlProcessHandle(*args, "--stats-out", str(stats)) as h:
        link = SimLink(h.ports.zenoh_endpoint)
        conn = mc.connect(h.ports.offboard)
        client = ScriptedCompanion(link, conn)
        t0 = time.monotonic()
        sub = link.session.declare_subscriber(link.keys.camera_image, client.on_frame)
        try:
            assert client.done.wait(120.0), f"only {len(client.stamps_us)} frames"
            wall_s = time.monotonic() - t0
            assert not client.errors, client.errors
            last_t_s = client.stamps_us[-1] * 1e-6
            link.wait_truth(lambda t: t.t_s >= last_t_s, 10.0)
        finally:
            sub.undeclare()
            conn.close()
            link.close()
    truth = [(t.t_s, t.pos_ned_m, t.vel_ned_m_s) for t in link.truths if t.t_s <= last_t_s]
    final = max((t for t in link.truths if t.t_s <= last_t_s), key=lambda t: t.t_s)
    frames = json.loads(stats.read_text())["frames"]
    return {"frames": frames, "stamps_us": client.stamps_us, "telemetry_before_frame": client.telemetry_before_frame,
            "seqs": client.seqs, "attitude_last": client.attitude_last,
            "final_pos": final.pos_ned_m, "mode": final.mode, "wall_s": wall_s, "truth": truth}  # fmt: skip


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("lockstep")
    return _fly_scripted("3", tmp), _fly_scripted("3", tmp)


def test_every_frame_is_held_for_its_ack_and_preceded_by_its_telemetry(two_runs):
    a, _ = two_runs
    stamps = a["stamps_us"]
    assert [s2 - s1 for s1, s2 in zip(stamps, stamps[1:], strict=False)] == [100_000] * (len(stamps) - 1)
    # Frame 1 may be held while this client connects: its telemetry then went out before the SITL knew
    # the client's address. Every frame after the first one seen must come after its telemetry.
    first_ok = a["telemetry_before_frame"][0] or a["seqs"][0] == 1
    assert first_ok and all(a["telemetry_before_frame"][1:]), (a["seqs"][:3], a["telemetry_before_frame"])
    assert all(a["attitude_last"][1:]), a["attitude_last"]
    # only frame 1 (published before the client subscribed) may have waited in vain
    assert a["frames"]["lockstep_dropped"] <= 1 and a["frames"]["lockstep_acked"] >= N_FRAMES, a["frames"]
    assert a["mode"] == "offboard"


def test_acknowledged_setpoints_are_flown(two_runs):
    a, _ = two_runs
    n, e, _ = a["final_pos"]
    # 2.5 s at 1.5 m/s north (ramped at 2 m/s^2), then 2 s at 0.5 m/s east
    assert 2.0 < n < 4.5 and 0.2 < e < 1.2, a["final_pos"]


def test_same_seed_same_flight_to_the_bit(two_runs):
    a, b = two_runs
    common = {t for t, *_ in a["truth"]} & {t for t, *_ in b["truth"]}
    assert len(common) >= 50
    ta = {t: (p, v) for t, p, v in a["truth"] if t in common}
    tb = {t: (p, v) for t, p, v in b["truth"] if t in common}
    assert ta == tb
    assert max(common) >= 4.9  # the whole flight (a run may start at frame 1 or 2: see frame 1 above)
