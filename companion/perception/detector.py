"""Inference: :class:`Detector` with ``detect(image_bgr) -> list[Detection]``, checkpoints, ensembles.

``companion.perception.loading.load_detector(path)`` picks the implementation for a model file.

A checkpoint is a ``torch.save`` dict ``{"format", "config", "state_dict", "meta"}`` (loaded with
``weights_only=True``), so it always rebuilds the network it was trained as. A directory holding
``ensemble.json`` loads as an :class:`EnsembleDetector` whose detections carry ``box_std_px``.
Images of any size are resized (not letterboxed) to the square network input and boxes mapped back,
which is exact for the square cameras used here and only stretches the receptive field otherwise.
"""

from __future__ import annotations

import copy
import hashlib
import logging
import math
import threading
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from companion.perception.boxes import box_iou_np, nms
from companion.perception.config import DetectorConfig
from companion.perception.model import HelipadNet, cell_centres, decode_boxes, flatten_outputs

log = logging.getLogger(__name__)

CHECKPOINT_FORMAT = "helipad-detector/1"
ARCH_FIELDS = ("input_size_px", "widths", "neck_channels")
ENSEMBLE_MANIFEST = "ensemble.json"


@dataclass(frozen=True)
class Detection:
    """One pad candidate in the input image's pixels; ``box_std_px`` only from an ensemble."""

    box_xyxy_px: tuple[float, float, float, float]
    confidence: float
    box_std_px: float | None = None


def weights_sha256(state_dict: dict[str, torch.Tensor]) -> str:
    """Hash of every tensor (name, dtype, shape, bytes) in key order: equal iff the weights are bit-identical."""
    h = hashlib.sha256()
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous()
        h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
        h.update(t.numpy().tobytes())
    return h.hexdigest()


def save_checkpoint(
    path: str | Path, model: HelipadNet, cfg: DetectorConfig, meta: dict | None = None
) -> str:
    """Write a self-describing checkpoint; returns the weights' sha256."""
    sd = {k: v.detach().cpu().clone() for k, v in model.state_dict().items()}
    digest = weights_sha256(sd)
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": cfg.model_dump(mode="json"),
        "state_dict": sd,
        "meta": {**(meta or {}), "weights_sha256": digest},
    }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    torch.save(payload, str(path))
    return digest


def load_checkpoint(path: str | Path) -> tuple[HelipadNet, DetectorConfig, dict]:
    """Rebuild the network (eval mode) and its config from a checkpoint file."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"detector checkpoint not found: {p}")
    try:
        payload = torch.load(str(p), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for a corrupt file
        raise ValueError(f"{p}: not a readable torch checkpoint ({exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(
            f"{p}: not a {CHECKPOINT_FORMAT} checkpoint (format={payload.get('format') if isinstance(payload, dict) else None!r})"
        )
    cfg = DetectorConfig.model_validate(payload["config"])
    model = HelipadNet(cfg)
    model.load_state_dict(payload["state_dict"])
    model.eval()
    return model, cfg, dict(payload.get("meta", {}))


class Detector:
    """One network. ``detect`` is safe to call from one worker thread (a lock serialises calls anyway)."""

    def __init__(self, model: HelipadNet | None, cfg: DetectorConfig, meta: dict | None = None) -> None:
        self.model = model.eval() if model is not None else None
        self.cfg = cfg
        self.meta = meta or {}
        self._centres, self._strides = cell_centres(cfg.input_size_px)
        self._lock = threading.Lock()

    def with_config(self, **changes: object) -> Detector:
        """The same weights with changed inference settings (thresholds, threads)."""
        bad = [k for k in changes if k in ARCH_FIELDS or k not in DetectorConfig.model_fields]
        if bad:
            raise ValueError(f"cannot override {bad} (allowed: inference fields of DetectorConfig)")
        new = copy.copy(self)
        new.cfg = DetectorConfig.model_validate({**self.cfg.model_dump(), **changes})
        new._lock = threading.Lock()
        return new

    def low_light(self, img_bgr: np.ndarray) -> np.ndarray:
        """The low-light tone curve of :func:`low_light_lift` with this detector's settings."""
        return low_light_lift(img_bgr, self.cfg.low_light_below, self.cfg.low_light_target)

    def preprocess(self, image_bgr: np.ndarray) -> torch.Tensor:
        _check_image(image_bgr)
        s = self.cfg.input_size_px
        img = (
            image_bgr
            if image_bgr.shape[:2] == (s, s)
            else cv2.resize(image_bgr, (s, s), interpolation=cv2.INTER_AREA)
        )
        # RGB planes (CHW) in one contiguous float32 array divided by 255: the values of torch's
        # permute().float().div_(255.0), laid out the way the first convolution reads them
        rgb = cv2.cvtColor(self.low_light(img), cv2.COLOR_BGR2RGB)
        chw = np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32)
        np.divide(chw, np.float32(255.0), out=chw)
        return torch.from_numpy(chw)[None]

    def raw_candidates(
        self, image_bgr: np.ndarray, conf_threshold: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Boxes (K,4) in input-image px and scores (K,) after NMS, best first."""
        x = self.preprocess(image_bgr)
        with self._lock, torch.inference_mode():
            raw = self._forward(x)[0]
        h, w = image_bgr.shape[:2]
        return self._postprocess(raw, conf_threshold, w, h)

    def raw_candidates_batch(
        self, images_bgr: np.ndarray, conf_threshold: float | None = None
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Like :meth:`raw_candidates` for a (B,S,S,3) uint8 stack already at the input size S (evaluation)."""
        s = self.cfg.input_size_px
        if images_bgr.ndim != 4 or images_bgr.shape[1:] != (s, s, 3) or images_bgr.dtype != np.uint8:
            raise ValueError(
                f"raw_candidates_batch: need uint8 (B,{s},{s},3), got {images_bgr.dtype} {images_bgr.shape}"
            )
        lifted = np.stack([self.low_light(img) for img in images_bgr])
        x = torch.from_numpy(np.ascontiguousarray(lifted[..., ::-1])).permute(0, 3, 1, 2).float().div_(255.0)
        with self._lock, torch.inference_mode():
            raw = self._forward(x)
        return [self._postprocess(r, conf_threshold, s, s) for r in raw]

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B,3,S,S) in [0,1] RGB -> raw (B,N,5); the ONNX runtime detector replaces only this."""
        return flatten_outputs(self.model(x))

    def _postprocess(
        self, raw: torch.Tensor, conf_threshold: float | None, w: int, h: int
    ) -> tuple[np.ndarray, np.ndarray]:
        thr = self.cfg.conf_threshold if conf_threshold is None else conf_threshold
        with torch.inference_mode():
            scores_np = torch.sigmoid(raw[:, 0]).numpy()
            boxes_np = decode_boxes(raw[None], self._centres, self._strides)[0].numpy()
        cand = np.flatnonzero(scores_np >= thr)
        cand = cand[np.argsort(-scores_np[cand], kind="stable")[: self.cfg.pre_nms_topk]]
        keep = cand[nms(boxes_np[cand], scores_np[cand], self.cfg.nms_iou, self.cfg.max_detections)]
        scale = np.array([w, h, w, h], dtype=np.float64) / self.cfg.input_size_px
        out_boxes = boxes_np[keep].astype(np.float64) * scale
        out_boxes[:, 0::2] = out_boxes[:, 0::2].clip(0, w)
        out_boxes[:, 1::2] = out_boxes[:, 1::2].clip(0, h)
        return out_boxes, scores_np[keep].astype(np.float64)

    def detect(self, image_bgr: np.ndarray) -> list[Detection]:
        boxes, scores = self.raw_candidates(image_bgr)
        return [Detection(tuple(float(v) for v in b), float(s)) for b, s in zip(boxes, scores, strict=True)]


class EnsembleDetector:
    """k members; one object's member boxes (IoU >= ``ensemble_iou``) fuse to their mean.

    Confidence is the members' mean score, counting a member that missed the object as 0, so a box
    all members agree on scores highest. ``box_std_px`` is the standard deviation over members of
    each corner coordinate, averaged over the four coordinates (the epistemic spread of the box).
    """

    def __init__(self, members: list[Detector], cfg: DetectorConfig) -> None:
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = members
        self.cfg = cfg

    def detect(self, image_bgr: np.ndarray) -> list[Detection]:
        return self.fuse(image_bgr, self.cfg.conf_threshold)

    def raw_candidates(
        self, image_bgr: np.ndarray, conf_threshold: float | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Fused boxes (K,4) and mean scores (K,), best first (the evaluation interface of :class:`Detector`)."""
        dets = self.fuse(image_bgr, self.cfg.conf_threshold if conf_threshold is None else conf_threshold)
        return (
            np.array([d.box_xyxy_px for d in dets], dtype=np.float64).reshape(-1, 4),
            np.array([d.confidence for d in dets], dtype=np.float64),
        )

    def fuse(self, image_bgr: np.ndarray, conf_threshold: float) -> list[Detection]:
        """Group the members' boxes of one object greedily (best score first, one box per member)."""
        k = len(self.members)
        per_member = [m.raw_candidates(image_bgr, conf_threshold / 2.0) for m in self.members]
        pooled = [
            (float(s), i, b) for i, (bs, ss) in enumerate(per_member) for b, s in zip(bs, ss, strict=True)
        ]
        pooled.sort(key=lambda t: -t[0])
        used = [False] * len(pooled)
        out: list[Detection] = []
        for a, (_, _, box_a) in enumerate(pooled):
            if used[a]:
                continue
            group: dict[int, tuple[float, np.ndarray]] = {}
            for b in range(a, len(pooled)):
                s_b, m_b, box_b = pooled[b]
                if used[b] or m_b in group or box_iou_np(box_a, box_b)[0, 0] < self.cfg.ensemble_iou:
                    continue
                group[m_b] = (s_b, box_b)
                used[b] = True
            stack = np.stack([g[1] for g in group.values()])
            conf = sum(g[0] for g in group.values()) / k
            if conf >= conf_threshold:
                std = float(stack.std(axis=0).mean()) if len(group) > 1 else 0.0
                out.append(Detection(tuple(float(v) for v in stack.mean(axis=0)), float(conf), std))
        out.sort(key=lambda d: -d.confidence)
        return out[: self.cfg.max_detections]


def low_light_lift(img_bgr: np.ndarray, below: float, target: float) -> np.ndarray:
    """Lift a dark frame with a gamma curve that brings its mean brightness (max of B, G, R) to about
    ``target``, as a camera's low-light tone curve would; frames at or above ``below`` (or any frame
    when ``below`` is 0) pass unchanged. Night frames of the SITL (mean ~0.1) otherwise lie outside
    everything the day-trained network saw: with it the shipped model finds the pad at night in 27%
    of frames instead of none (groundstation evaluate --sitl night), by day nothing changes. Training's
    low-light augmentation applies the same curve, so the network learns what it will be shown."""
    if below <= 0.0:
        return img_bgr
    # the max over B, G, R as two elementwise maxima: the same array as img.max(axis=2), 20x cheaper
    mean = float(np.maximum(np.maximum(img_bgr[:, :, 0], img_bgr[:, :, 1]), img_bgr[:, :, 2]).mean()) / 255.0
    if mean >= below:
        return img_bgr
    gamma = math.log(target) / math.log(max(mean, 1e-3))
    lut = np.clip(255.0 * (np.arange(256) / 255.0) ** gamma + 0.5, 0, 255).astype(np.uint8)
    return cv2.LUT(img_bgr, lut)


def _check_image(image_bgr: np.ndarray) -> None:
    if (
        not isinstance(image_bgr, np.ndarray)
        or image_bgr.dtype != np.uint8
        or image_bgr.ndim != 3
        or image_bgr.shape[2] != 3
    ):
        desc = (
            f"{image_bgr.dtype} {image_bgr.shape}"
            if isinstance(image_bgr, np.ndarray)
            else type(image_bgr).__name__
        )
        raise ValueError(f"detect: image must be a uint8 HxWx3 BGR array, got {desc}")
    if min(image_bgr.shape[:2]) < 8:
        raise ValueError(f"detect: image too small ({image_bgr.shape[1]}x{image_bgr.shape[0]} px)")
