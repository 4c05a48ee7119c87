"""Camera sources: the Zenoh camera contract, or any OpenCV VideoCapture source."""

from companion.camera.frames import DecodedFrame, FrameStats, LatestSlot, decode_payload
from companion.camera.opencv_source import OpenCvCameraSource, intrinsics_from_config, parse_source
from companion.camera.zenoh_source import ZenohCameraSource

__all__ = [
    "DecodedFrame",
    "FrameStats",
    "LatestSlot",
    "OpenCvCameraSource",
    "ZenohCameraSource",
    "decode_payload",
    "intrinsics_from_config",
    "parse_source",
]
