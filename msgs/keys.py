"""Zenoh key expressions and per-instance ports, in one place (see DESIGN.md, "Processes and links").

Instance N (0-based) runs vehicle id N+1: MAVLink sysid N+1, offboard-API port 14540+N, ground-station
port 14550+N, the SITL's Zenoh peer listening on tcp/127.0.0.1:{7447+N}, keys under ``vtol/{N+1}``.
"""

from __future__ import annotations

from dataclasses import dataclass

MAVLINK_OFFBOARD_BASE_PORT = 14540
MAVLINK_GCS_BASE_PORT = 14550
ZENOH_BASE_PORT = 7447
MAX_INSTANCES = 10  # 14540+N must stay below the GCS base port


@dataclass(frozen=True)
class InstancePorts:
    instance: int
    sysid: int
    mavlink_offboard_port: int
    mavlink_gcs_port: int
    zenoh_port: int

    @property
    def zenoh_endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.zenoh_port}"


def instance_ports(instance: int) -> InstancePorts:
    if not 0 <= instance < MAX_INSTANCES:
        raise ValueError(f"instance must be in [0, {MAX_INSTANCES - 1}], got {instance}")
    return InstancePorts(
        instance=instance,
        sysid=instance + 1,
        mavlink_offboard_port=MAVLINK_OFFBOARD_BASE_PORT + instance,
        mavlink_gcs_port=MAVLINK_GCS_BASE_PORT + instance,
        zenoh_port=ZENOH_BASE_PORT + instance,
    )


@dataclass(frozen=True)
class Keys:
    """Key expressions for one vehicle. ``Keys.for_vehicle(1).camera_image == 'vtol/1/camera/down/image'``."""

    prefix: str

    @classmethod
    def for_vehicle(cls, vehicle_id: int) -> Keys:
        return cls(prefix=f"vtol/{vehicle_id}")

    @classmethod
    def for_instance(cls, instance: int) -> Keys:
        return cls.for_vehicle(instance_ports(instance).sysid)

    @property
    def camera_image(self) -> str:
        return f"{self.prefix}/camera/down/image"

    @property
    def sim_truth(self) -> str:
        return f"{self.prefix}/sim/truth"

    @property
    def sim_control(self) -> str:
        return f"{self.prefix}/sim/control"

    @property
    def sim_frame_ack(self) -> str:
        """Lockstep handshake: the companion's acknowledgement of a camera frame (see msgs.lockstep)."""
        return f"{self.prefix}/sim/lockstep/ack"

    @property
    def companion_status(self) -> str:
        return f"{self.prefix}/companion/status"

    @property
    def companion_detections(self) -> str:
        """Per camera frame: the detector's boxes and the selected track (``msgs.companion.FrameDetections``)."""
        return f"{self.prefix}/companion/detections"

    @property
    def companion_command(self) -> str:
        return f"{self.prefix}/companion/command"
