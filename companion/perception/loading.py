"""``load_detector(path)``: the one entry point that knows every model format.

A ``.pt`` checkpoint loads as a :class:`~companion.perception.detector.Detector`, an ``.onnx`` file as an
:class:`~companion.perception.onnx_runtime.OnnxDetector`, a folder with ``ensemble.json`` as an
:class:`~companion.perception.detector.EnsembleDetector`. It sits above both implementations, so
neither imports the other's loader (``onnx_runtime`` builds on ``detector``, never the reverse).
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import torch

from companion.perception.detector import ENSEMBLE_MANIFEST, Detector, EnsembleDetector, load_checkpoint

log = logging.getLogger(__name__)


def load_detector(
    path: str | Path, overrides: dict | None = None, runtime: str = "torch"
) -> Detector | EnsembleDetector:
    """A checkpoint file -> :class:`Detector`; an ensemble directory -> :class:`EnsembleDetector`.

    ``overrides`` change inference fields of the stored config (e.g. ``{"conf_threshold": 0.1}``);
    architecture fields cannot be overridden (they must match the weights). Sets torch's thread count
    from the config (process-wide: the companion runs one detector; training code never calls this).
    """
    p = Path(path)
    if runtime not in ("torch", "onnx"):
        raise ValueError(f"runtime must be 'torch' or 'onnx', got {runtime!r}")
    if runtime == "onnx" and p.suffix == ".pt":
        from companion.perception.onnx_runtime import cached_onnx

        p = cached_onnx(p)
    if p.suffix == ".onnx":
        from companion.perception.onnx_runtime import load_onnx_detector  # onnxruntime only when asked for

        threads = (overrides or {}).get("num_threads")
        det = load_onnx_detector(p, num_threads=threads)
        return det.with_config(**overrides) if overrides else det
    if p.is_dir():
        manifest = p / ENSEMBLE_MANIFEST
        if not manifest.is_file():
            raise FileNotFoundError(f"{p}: a directory model needs {ENSEMBLE_MANIFEST}")
        names = json.loads(manifest.read_text())["members"]
        members = [_single(p / n, overrides) for n in names]
        log.info("loaded ensemble of %d members from %s", len(members), p)
        torch.set_num_threads(members[0].cfg.num_threads)
        return EnsembleDetector(members, members[0].cfg)
    det = _single(p, overrides)
    torch.set_num_threads(det.cfg.num_threads)
    return det


def _single(path: Path, overrides: dict | None) -> Detector:
    model, cfg, meta = load_checkpoint(path)
    det = Detector(model, cfg, meta)
    return det.with_config(**overrides) if overrides else det
