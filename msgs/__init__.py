"""Contracts between the processes: Zenoh key expressions and the messages that travel on them.

Every cross-process message is a frozen dataclass with a timestamp, SI units in its field names and
one ``encode``/``decode`` pair. Both sides import these; nothing else defines a wire format.
"""

from msgs.camera import CameraFrame, CameraHeader
from msgs.companion import CompanionCommand, CompanionPhase, CompanionStatus, FrameDetections
from msgs.errors import MessageError
from msgs.keys import Keys, instance_ports
from msgs.lockstep import ClockMode, FrameAck
from msgs.sim import SimControlReply, SimControlRequest, SimOp, SimTruth

__all__ = [
    "CameraFrame",
    "CameraHeader",
    "ClockMode",
    "CompanionCommand",
    "CompanionPhase",
    "CompanionStatus",
    "FrameAck",
    "FrameDetections",
    "Keys",
    "MessageError",
    "SimControlReply",
    "SimControlRequest",
    "SimOp",
    "SimTruth",
    "instance_ports",
]
