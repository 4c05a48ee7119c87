"""The host-side attitude helpers agree with the JAX vehicle model's conventions and refuse bad input."""

from __future__ import annotations

import numpy as np
import pytest

from msgs.attitude import euler_to_quat, quat_to_rot
from sitl.vehicle.controller import quat_to_euler
from sitl.vehicle.forces import quat_to_dcm


def test_heading_east_turns_the_nose_east_and_pitch_up_raises_it():
    r = quat_to_rot(euler_to_quat(0.0, 0.0, np.pi / 2))
    np.testing.assert_allclose(r @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)  # body x -> east
    r = quat_to_rot(euler_to_quat(0.0, np.radians(10.0), 0.0))
    assert (r @ [1.0, 0.0, 0.0])[2] < 0.0  # nose up: body x points up (negative down)


@pytest.mark.parametrize("euler", [(0.1, -0.2, 2.5), (-0.4, 0.3, -1.0), (0.0, 0.0, 0.0)])
def test_same_rotation_and_angles_as_the_vehicle_model(euler):
    q = euler_to_quat(*euler)
    np.testing.assert_allclose(quat_to_rot(q), np.asarray(quat_to_dcm(np.float32(q))), atol=1e-6)
    np.testing.assert_allclose([float(a) for a in quat_to_euler(np.float32(q))], euler, atol=1e-5)
    np.testing.assert_allclose(quat_to_rot(3.0 * q), quat_to_rot(q), atol=1e-12)  # normalised


@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0, 0.0), (np.nan, 1.0, 0.0, 0.0), (1.0, 0.0, 0.0)])
def test_bad_quaternion_is_refused_naming_the_value(bad):
    with pytest.raises(ValueError, match="quaternion"):
        quat_to_rot(bad)
