"""The downward camera: pinhole renderer of the world with lighting, weather and sensor effects.

Public API (interface 2): ``Camera.from_config(...)``, ``cam.set_condition(name, seed)``,
``cam.render(pos_ned_m, quat_wxyz, vel_ned_m_s, omega_body_rad_s, t_s) -> RenderedFrame``,
``cam.encode(frame, seq, stamp_us) -> (payload, msgs.CameraHeader)``, ``cam.rate_hz``.
"""

from sitl.camera.config import CameraConfig, Condition, ConditionConfig, load_camera_config, load_condition
from sitl.camera.geometry import CameraPose, Pinhole, euler_to_quat
from sitl.camera.renderer import Camera, RenderedFrame

__all__ = [
    "Camera",
    "CameraConfig",
    "CameraPose",
    "Condition",
    "ConditionConfig",
    "Pinhole",
    "RenderedFrame",
    "load_camera_config",
    "load_condition",
    "euler_to_quat",
]
