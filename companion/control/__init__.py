"""Landing control: camera geometry, PID axes, and the box-error-to-velocity landing controller."""

from companion.control.geometry import Intrinsics, euler_to_quat, ground_offset_ned, ned_to_pixel, quat_to_rot
from companion.control.landing import BoxError, LandingController
from companion.control.pid import PidAxis

__all__ = [
    "BoxError",
    "Intrinsics",
    "LandingController",
    "PidAxis",
    "euler_to_quat",
    "ground_offset_ned",
    "ned_to_pixel",
    "quat_to_rot",
]
