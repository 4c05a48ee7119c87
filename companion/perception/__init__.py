"""Helipad detection for the companion: a compact anchor-free detector, its checkpoints and ensembles.

Public API (interface 3): ``load_detector(path) -> Detector | EnsembleDetector`` and
``detect(image_bgr) -> list[Detection]``. Training lives in ``groundstation.perception``.
"""

from companion.perception.config import DetectorConfig, load_detector_config
from companion.perception.detector import (
    Detection,
    Detector,
    EnsembleDetector,
    load_checkpoint,
    save_checkpoint,
    weights_sha256,
)
from companion.perception.loading import load_detector
from companion.perception.model import HelipadNet

__all__ = [
    "Detection",
    "Detector",
    "DetectorConfig",
    "EnsembleDetector",
    "HelipadNet",
    "load_checkpoint",
    "load_detector",
    "load_detector_config",
    "save_checkpoint",
    "weights_sha256",
]
