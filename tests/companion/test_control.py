import math

import numpy as np
import pytest

from companion.config import ControlConfig, PidAxisConfig
from companion.control import (
    Intrinsics,
    LandingController,
    PidAxis,
    euler_to_quat,
    ground_offset_ned,
    ned_to_pixel,
    quat_to_rot,
)

K = Intrinsics(fx=224.0, fy=224.0, cx=224.0, cy=224.0, width_px=448, height_px=448)  # 90 deg, 448 px
LEVEL = euler_to_quat(0.0, 0.0, 0.0)


def test_quaternion_is_body_to_ned():
    r = quat_to_rot(euler_to_quat(0.0, 0.0, math.radians(90)))  # heading east
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 1, 0], atol=1e-12)  # nose points east
    np.testing.assert_allclose(r @ [0, 1, 0], [-1, 0, 0], atol=1e-12)  # right wing points south
    np.testing.assert_allclose(quat_to_rot(LEVEL), np.eye(3), atol=1e-12)


def test_image_axes_level_north():
    # top of the image is the nose (north), image right is the right wing (east)
    ahead = ground_offset_ned(224, 100, K, LEVEL, 10.0)
    right = ground_offset_ned(300, 224, K, LEVEL, 10.0)
    assert ahead[0] > 0 and abs(ahead[1]) < 1e-9
    assert right[1] > 0 and abs(right[0]) < 1e-9
    np.testing.assert_allclose(
        ground_offset_ned(224 + 224, 224, K, LEVEL, 10.0), [0, 10.0], atol=1e-9
    )  # 45 deg


def test_yaw_rotates_the_offset_into_ned():
    q_east = euler_to_quat(0.0, 0.0, math.radians(90))
    ahead = ground_offset_ned(224, 100, K, q_east, 10.0)  # the nose points east now
    assert ahead[1] > 0 and abs(ahead[0]) < 1e-9
    q_sw = euler_to_quat(0.0, 0.0, math.radians(-135))
    ahead = ground_offset_ned(224, 0, K, q_sw, 10.0)
    np.testing.assert_allclose(ahead, 10.0 * np.array([-1, -1]) / math.sqrt(2), atol=1e-9)


@pytest.mark.parametrize("roll_deg,pitch_deg,yaw_deg", [(10, 0, 0), (0, 8, 0), (-6, 5, 120), (12, -7, -60)])
def test_attitude_is_compensated(roll_deg, pitch_deg, yaw_deg):
    # a pad 3 m north, 2 m east and 20 m below: wherever it appears in the tilted image, it maps back
    q = euler_to_quat(*np.radians([roll_deg, pitch_deg, yaw_deg]))
    pad = np.array([3.0, 2.0, 20.0])
    u, v = ned_to_pixel(pad, K, q)
    np.testing.assert_allclose(ground_offset_ned(u, v, K, q, 20.0), pad[:2], atol=1e-9)


def test_tilt_moves_what_the_centre_pixel_sees():
    # rolled right (right wing down) the camera looks left (west); nose up, it looks ahead (north)
    west = ground_offset_ned(224, 224, K, euler_to_quat(math.radians(10), 0, 0), 20.0)
    ahead = ground_offset_ned(224, 224, K, euler_to_quat(0, math.radians(10), 0), 20.0)
    np.testing.assert_allclose(west, [0, -20 * math.tan(math.radians(10))], atol=1e-9)
    np.testing.assert_allclose(ahead, [20 * math.tan(math.radians(10)), 0], atol=1e-9)
    assert ground_offset_ned(224, 224, K, euler_to_quat(0, math.radians(100), 0), 20.0) is None


def test_pid_anti_windup_and_no_derivative_kick():
    pid = PidAxis(kp=1.0, ki=1.0, kd=1.0, integral_limit=0.3, derivative_tau_s=0.2)
    assert pid.update(0.5, 0.1) == pytest.approx(0.5 + 0.05)  # P + I, no D on the first update
    for _ in range(200):  # a long saturated error
        out = pid.update(10.0, 0.1, out_limit=1.0)
    assert out == 1.0 and pid.integral <= 0.3 + 1e-12
    # error reverses: the output follows at once, there is no wound-up integral to unwind
    assert pid.update(-1.0, 0.1, out_limit=1.0) < 0


def test_pid_derivative_is_filtered():
    pid = PidAxis(kp=0.0, ki=0.0, kd=1.0, integral_limit=1.0, derivative_tau_s=0.5)
    pid.update(0.0, 0.1)
    first = pid.update(1.0, 0.1)  # raw derivative 10: the filter passes dt/(tau+dt) of it
    assert first == pytest.approx(10.0 * 0.1 / 0.6)
    outs = [pid.update(1.0 + 0.1 * k, 0.1) for k in range(1, 60)]  # a ramp of 1/s
    assert outs[-1] == pytest.approx(1.0, rel=1e-3)


def box_of(pad_ned_rel, q, half_size_m=5.0):
    """Image box of a square pad of side 2*half_size_m at a NED offset from the camera."""
    corners = [
        pad_ned_rel + [dx, dy, 0.0]
        for dx in (-half_size_m, half_size_m)
        for dy in (-half_size_m, half_size_m)
    ]
    uv = np.array([ned_to_pixel(c, K, q) for c in corners])
    return (uv[:, 0].min(), uv[:, 1].min(), uv[:, 0].max(), uv[:, 1].max())


def make_controller(**kw):
    return LandingController(ControlConfig(**kw))


def test_command_signs_in_ned():
    ctl = make_controller(max_accel_m_s2=20.0)
    q = euler_to_quat(0, 0, math.radians(90))  # heading east
    err = ctl.box_error(box_of(np.array([3.0, -2.0, 25.0]), q), K, q, 25.0)  # pad north-west, far below
    np.testing.assert_allclose(err.error_ned_m[:2], [3.0, -2.0], atol=1e-6)
    assert err.error_ned_m[2] > 0 and err.aligned and not err.overflow
    cmd = ctl.track(err, 0.1)
    assert cmd[0] > 0 and cmd[1] < 0 and cmd[2] > 0  # north, west, down


def test_limits_cone_and_acceleration():
    ctl = make_controller(max_horizontal_speed_m_s=1.0, max_accel_m_s2=2.0, align_cone_deg=10.0)
    err = ctl.box_error(box_of(np.array([15.0, 15.0, 30.0]), LEVEL), K, LEVEL, 30.0)
    assert not err.aligned
    prev = np.zeros(3)
    for _ in range(30):
        cmd = ctl.track(err, 0.1)
        assert np.linalg.norm(cmd - prev) <= 2.0 * 0.1 + 1e-9  # acceleration limit
        assert cmd[2] <= 0.0  # outside the cone: never descend
        prev = cmd
    assert np.linalg.norm(cmd[:2]) == pytest.approx(1.0)  # speed limit, as a vector
    np.testing.assert_allclose(cmd[:2] / np.linalg.norm(cmd[:2]), [1, 1] / np.sqrt(2), atol=1e-6)


def test_overflow_when_the_pad_fills_the_target_box():
    ctl = make_controller(target_box_frac=0.5)
    far = ctl.box_error(box_of(np.array([0.0, 0.0, 30.0]), LEVEL), K, LEVEL, 30.0)
    near = ctl.box_error(box_of(np.array([0.0, 0.0, 9.0]), LEVEL), K, LEVEL, 9.0)
    assert not far.overflow and near.overflow and near.error_ned_m[2] <= 0


def test_closed_loop_point_mass_reaches_the_hand_over_over_the_pad():
    """A kinematic vehicle with a 0.5 s velocity lag, seeing a 10 m pad, ends above it at hand-over."""
    ctl = make_controller(
        horizontal=PidAxisConfig(kp=0.4, ki=0.02, kd=0.1), vertical=PidAxisConfig(kp=0.3), target_box_frac=0.5
    )
    pos, vel, dt = np.array([8.0, -3.0, -30.0]), np.zeros(3), 0.1  # pad at the origin
    for _ in range(900):
        q = euler_to_quat(0.0, 0.0, math.radians(30))
        err = ctl.box_error(box_of(-pos, q), K, q, -pos[2])
        if err.overflow and err.aligned:
            break
        cmd = ctl.track(err, dt, pos)
        vel += (cmd - vel) * dt / 0.5
        pos += vel * dt
    assert err.overflow and err.aligned
    # hand-over at 90% of the target size; yawed 30 deg, the square's image box is 1.37x wider
    h_handover = 10.0 * (math.cos(math.radians(30)) + math.sin(math.radians(30))) / 0.9
    assert np.linalg.norm(pos[:2]) < 1.0 and -pos[2] == pytest.approx(h_handover, abs=0.5)
    np.testing.assert_allclose(ctl.pad_estimate_ned_m, [0, 0], atol=1.0)


def test_final_descent_flares_to_touchdown_speed():
    ctl = make_controller(
        final_descent_speed_m_s=1.0, touchdown_speed_m_s=0.4, flare_range_m=4.0, max_accel_m_s2=20.0
    )
    speeds = {r: ctl.final(0.1, None, r)[2] for r in (10.0, 4.0, 2.0, 0.0)}
    assert speeds[10.0] == pytest.approx(1.0) and speeds[4.0] == pytest.approx(1.0)
    assert speeds[2.0] == pytest.approx(0.7) and speeds[0.0] == pytest.approx(0.4)
