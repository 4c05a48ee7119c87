"""Optional ONNX path: export a checkpoint to ONNX and run it with onnxruntime, same post-processing.

The exported graph maps a (B,3,S,S) float RGB batch in [0,1] to the raw (B,N,5) cell outputs; the
detector config travels in the model's metadata (``detector_config``, JSON), so ``load_detector``
rebuilds the same thresholds and input size. Decoding and NMS stay in Python, shared with torch.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from pathlib import Path

import numpy as np
import torch

from companion.perception.config import DetectorConfig
from companion.perception.detector import Detector, load_checkpoint
from companion.perception.model import flatten_outputs

OPSET = 17


class _Flat(torch.nn.Module):
    def __init__(self, net: torch.nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return flatten_outputs(self.net(x))


def export_onnx(checkpoint: str | Path, out: str | Path) -> Path:
    """Write ``out`` (.onnx) from a checkpoint; dynamic batch, fixed input size."""
    import onnx

    model, cfg, meta = load_checkpoint(checkpoint)
    s = cfg.input_size_px
    out = Path(out)
    with (
        warnings.catch_warnings()
    ):  # the dynamo exporter needs onnxscript (not a dependency): keep the legacy one
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            _Flat(model).eval(),
            (torch.zeros(1, 3, s, s),),
            str(out),
            input_names=["images"],
            output_names=["raw"],
            dynamic_axes={"images": {0: "batch"}, "raw": {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )
    proto = onnx.load(str(out))
    entry = proto.metadata_props.add()
    entry.key, entry.value = "detector_config", json.dumps(cfg.model_dump(mode="json"))
    sha = proto.metadata_props.add()
    sha.key, sha.value = "weights_sha256", str(meta.get("weights_sha256", ""))
    onnx.save(proto, str(out))
    return out


class OnnxDetector(Detector):
    """:class:`Detector` whose forward pass runs in onnxruntime."""

    def __init__(self, session, cfg: DetectorConfig, meta: dict | None = None) -> None:
        super().__init__(None, cfg, meta)
        self.session = session

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        (raw,) = self.session.run(["raw"], {"images": x.numpy().astype(np.float32)})
        return torch.from_numpy(raw)


def cached_onnx(checkpoint: str | Path, cache_dir: str | Path | None = None) -> Path:
    """The ONNX export of a checkpoint, made once and kept under the cache keyed by the file's sha256
    (written to a temporary name and renamed, so pairs starting together never read half a file)."""
    src = Path(checkpoint)
    if not src.is_file():
        raise FileNotFoundError(f"checkpoint not found: {src}")
    digest = hashlib.sha256(src.read_bytes()).hexdigest()
    root = (
        Path(cache_dir)
        if cache_dir
        else Path(os.environ.get("VTOL_CACHE_DIR", Path.home() / ".cache" / "vtol-landing"))
    )
    out = root / "onnx" / f"{digest}.onnx"
    if not out.is_file():
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        export_onnx(src, tmp)
        os.replace(tmp, out)
    return out


def load_onnx_detector(path: str | Path, num_threads: int | None = None) -> OnnxDetector:
    """An exported model in onnxruntime, on ``num_threads`` threads (default: the stored config's),
    with its thread pool not spinning between frames (a spinning pool burns a core the SITL needs)."""
    import onnxruntime as ort

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"ONNX model not found: {p}")
    opts = ort.SessionOptions()
    session = ort.InferenceSession(str(p), opts, providers=["CPUExecutionProvider"])
    meta = session.get_modelmeta().custom_metadata_map
    if "detector_config" not in meta:
        raise ValueError(f"{p}: no 'detector_config' metadata (not exported by export_onnx)")
    cfg = DetectorConfig.model_validate(json.loads(meta["detector_config"]))
    opts.intra_op_num_threads = num_threads or cfg.num_threads
    opts.inter_op_num_threads = 1
    opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
    session = ort.InferenceSession(str(p), opts, providers=["CPUExecutionProvider"])
    return OnnxDetector(session, cfg, {"weights_sha256": meta.get("weights_sha256")})
