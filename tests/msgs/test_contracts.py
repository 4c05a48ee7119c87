import math

import pytest

from msgs import (
    CameraFrame,
    CameraHeader,
    CompanionCommand,
    CompanionPhase,
    CompanionStatus,
    FrameAck,
    Keys,
    MessageError,
    SimControlReply,
    SimControlRequest,
    SimOp,
    SimTruth,
    instance_ports,
)
from msgs.companion import CompanionOp
from msgs.config import ConfigError, FrozenConfig, load_config


def test_keys_and_ports_follow_instance():
    p = instance_ports(2)
    assert (p.sysid, p.mavlink_offboard_port, p.mavlink_gcs_port, p.zenoh_port) == (3, 14542, 14552, 7449)
    assert Keys.for_instance(0).camera_image == "vtol/1/camera/down/image"
    assert Keys.for_vehicle(3).sim_control == "vtol/3/sim/control"
    with pytest.raises(ValueError, match="instance"):
        instance_ports(10)


def test_camera_header_roundtrip_and_errors():
    h = CameraHeader(
        seq=3, stamp_us=100000, width=448, height=448, encoding="jpeg", fx=224.0, fy=224.0, cx=224.0, cy=224.0
    )
    assert CameraHeader.decode(h.encode()) == h
    with pytest.raises(MessageError, match="'width'"):
        CameraHeader.decode(h.encode().replace(b'"width":448', b'"width":-1'))
    with pytest.raises(MessageError, match="encoding"):
        CameraHeader.decode(h.encode().replace(b"jpeg", b"gif"))
    with pytest.raises(MessageError, match="JSON"):
        CameraHeader.decode(b"\xff\x00garbage")
    with pytest.raises(MessageError, match="attachment"):
        CameraFrame.from_wire(b"abc", None)
    with pytest.raises(MessageError, match="empty"):
        CameraFrame.from_wire(b"", h.encode())


def test_frame_ack_roundtrip_and_match():
    a = FrameAck(seq=5, stamp_us=500000, setpoint_seq=4, vel_ned_m_s=(0.1, -0.2, 0.3), yaw_deg=90.0)
    b = FrameAck.decode(a.encode())
    assert b.seq == 5 and b.setpoint_seq == 4
    assert b.matches_setpoint((0.1, -0.2, 0.3), math.radians(90.0), None)
    assert not b.matches_setpoint((0.1, -0.2, 0.31), math.radians(90.0), None)
    assert not b.matches_setpoint((0.1, -0.2, 0.3), math.radians(91.0), None)
    assert FrameAck.decode(FrameAck(seq=1, stamp_us=0).encode()).matches_setpoint((9, 9, 9), None, None)


def test_sim_control_roundtrip_and_errors():
    r = SimControlRequest(
        op=SimOp.RESET, start_ned_m=(1.0, 2.0, -30.0), yaw_deg=10.0, condition="night", seed=3
    )
    assert SimControlRequest.decode(r.encode()) == r
    with pytest.raises(MessageError, match="unknown op"):
        SimControlRequest.decode(b'{"op": "explode"}')
    with pytest.raises(MessageError, match="unknown field"):
        SimControlRequest.decode(b'{"op": "pause", "bogus": 1}')
    with pytest.raises(MessageError, match="start_ned_m"):
        SimControlRequest.decode(b'{"op": "reset", "start_ned_m": [1, 2]}')
    rep = SimControlReply(ok=False, error="nope")
    assert SimControlReply.decode(rep.encode()) == rep
    rep2 = SimControlReply(ok=True, data={"t_s": 1.5})
    assert SimControlReply.decode(rep2.encode()) == rep2


def test_truth_and_status_roundtrip():
    t = SimTruth(
        t_s=1.0,
        pos_ned_m=(1, 2, -3),
        vel_ned_m_s=(0, 0, 0),
        quat_wxyz=(1, 0, 0, 0),
        landed=False,
        armed=True,
        mode="OFFBOARD",
        pad_ned_m=(0, 0, 0),
        pad_box_px=(1, 2, 3, 4),
        frame_seq=7,
        condition="day",
    )
    assert SimTruth.decode(t.encode()) == t
    s = CompanionStatus(
        stamp_us=10,
        phase=CompanionPhase.TRACK,
        track_id=1,
        track_box_px=(1, 2, 3, 4),
        confidence=0.9,
        error_ned_m=(1, 0, 2),
        cmd_vel_ned_m_s=(0.5, 0, 0.3),
    )
    assert CompanionStatus.decode(s.encode()) == s
    assert CompanionCommand.decode(CompanionCommand(CompanionOp.LAND).encode()).op is CompanionOp.LAND
    with pytest.raises(MessageError):
        CompanionCommand.decode(b'{"op": "fly"}')


class _Sec(FrozenConfig):
    rate_hz: float = 10.0


class _Cfg(FrozenConfig):
    name: str = "x"
    sec: _Sec = _Sec()


def test_config_loader_names_bad_field(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("sec:\n  rate_hz: 5\n  bogus: 1\n")
    with pytest.raises(ConfigError, match=r"sec\.bogus.*unknown key"):
        load_config(_Cfg, f)
    f.write_text("sec:\n  rate_hz: 5\n")
    assert load_config(_Cfg, f, {"name": "y"}).sec.rate_hz == 5
    with pytest.raises(ConfigError, match="not found"):
        load_config(_Cfg, tmp_path / "missing.yaml")
