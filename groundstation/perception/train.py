"""Deterministic detector training: same data, knobs, seed and init -> bit-identical weights.

Determinism comes from: weights initialised under ``torch.manual_seed(seed)``; batch order from
``default_rng([seed, epoch])``; every sample's augmentation from its own RNG ``(seed, epoch, index)``
(index into the full split, so a subset for the ensemble draws the same augmentations); a fixed
torch thread count; ``torch.use_deterministic_algorithms(True)``; no data-loader worker processes.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from pydantic import Field
from tqdm import tqdm

from companion.perception import (
    Detector,
    DetectorConfig,
    EnsembleDetector,
    HelipadNet,
    load_checkpoint,
    save_checkpoint,
)
from companion.perception.model import cell_centres, flatten_outputs
from groundstation.perception.augment import augment, sample_rng
from groundstation.perception.data import SplitData
from groundstation.perception.loss import assign_targets, detection_loss
from groundstation.perception.metrics import coco_map, precision_recall
from groundstation.perception.sensor_augment import SensorAugment, apply_sensor
from msgs.config import FrozenConfig, load_config

log = logging.getLogger(__name__)
DEFAULT_TRAIN_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "train.yaml"
MIN_LR_FRACTION = 0.05


class TrainConfig(FrozenConfig):
    epochs: int = Field(30, ge=1, le=1000, description="passes over the training split")
    batch_size: int = Field(16, ge=1, le=1024, description="images per optimiser step")
    lr: float = Field(0.003, gt=0.0, le=1.0, description="AdamW peak learning rate from scratch")
    finetune_lr: float = Field(
        0.001, gt=0.0, le=1.0, description="peak learning rate when fine-tuning (--init)"
    )
    weight_decay: float = Field(0.0005, ge=0.0, le=1.0, description="AdamW decoupled weight decay")
    warmup_epochs: float = Field(1.0, ge=0.0, le=100.0, description="linear warm-up length, epochs")
    num_threads: int = Field(1, ge=1, le=64, description="torch intra-op threads (fixed for determinism)")
    eval_conf_threshold: float = Field(0.001, ge=0.0, le=1.0, description="score floor for mAP")
    pr_conf_threshold: float = Field(0.25, ge=0.0, le=1.0, description="score floor for precision/recall")
    eval_every_epochs: int = Field(1, ge=1, le=1000, description="validation period, epochs")


def load_train_config(
    path: str | Path | None = DEFAULT_TRAIN_CONFIG, overrides: dict | None = None
) -> TrainConfig:
    return load_config(TrainConfig, path, overrides)


@dataclass
class TrainResult:
    model: HelipadNet
    cfg: DetectorConfig
    history: list[dict] = field(default_factory=list)
    images_per_s: float = 0.0
    wall_time_s: float = 0.0


def evaluate_split(
    detector: Detector | EnsembleDetector, data: SplitData, eval_conf: float, pr_conf: float, batch: int = 32
) -> dict:
    """mAP50, mAP50-95 (pycocotools), precision and recall of ``detector`` on a cached split."""
    dets: list[tuple[np.ndarray, np.ndarray]] = []
    if isinstance(detector, EnsembleDetector):
        dets = [detector.raw_candidates(img, eval_conf) for img in data.images]
    for i in range(0, len(data), batch) if isinstance(detector, Detector) else ():
        dets += detector.raw_candidates_batch(data.images[i : i + batch], eval_conf)
    map50, map50_95 = coco_map(data.boxes, dets)
    precision, recall = precision_recall(data.boxes, dets, pr_conf)
    return {"map50": map50, "map50_95": map50_95, "precision": precision, "recall": recall}


def _lr_at(step: int, total: int, warmup: int, peak: float) -> float:
    if step < warmup:
        return peak * (step + 1) / warmup
    t = (step - warmup) / max(total - warmup, 1)
    return peak * (MIN_LR_FRACTION + (1 - MIN_LR_FRACTION) * 0.5 * (1 + math.cos(math.pi * t)))


def _batch(
    data: SplitData,
    idx: np.ndarray,
    index_base: np.ndarray,
    scale: float,
    brightness: float,
    seed: int,
    epoch: int,
    centres: np.ndarray,
    strides: np.ndarray,
    sensor: SensorAugment | None = None,
    dcfg: DetectorConfig | None = None,
) -> tuple[torch.Tensor, ...]:
    imgs, poss, tgts = [], [], []
    for i in idx:
        k = int(index_base[i])
        img, boxes = augment(data.images[i], data.boxes[i], scale, brightness, sample_rng(seed, epoch, k))
        if sensor is not None and sensor.active:
            img = apply_sensor(
                img, sensor, seed, epoch, k, dcfg.low_light_below, dcfg.low_light_target, boxes
            )
        pos, tgt = assign_targets(boxes, centres, strides)
        imgs.append(img[..., ::-1])
        poss.append(pos)
        tgts.append(tgt)
    x = torch.from_numpy(np.ascontiguousarray(np.stack(imgs))).permute(0, 3, 1, 2).float().div_(255.0)
    return x, torch.from_numpy(np.stack(poss)), torch.from_numpy(np.stack(tgts))


def train(
    train_data: SplitData,
    val_data: SplitData,
    *,
    scale: float,
    brightness: float,
    seed: int,
    tcfg: TrainConfig,
    dcfg: DetectorConfig,
    init: str | Path | None = None,
    index_base: np.ndarray | None = None,
    progress: bool = True,
    sensor: SensorAugment | None = None,
) -> TrainResult:
    """Train (or fine-tune from ``init``) on cached splits; validates per ``eval_every_epochs``.

    ``sensor``: the sensor-effect augmentation strengths (None or all 0: none, the base recipe)."""
    if len(train_data) == 0:
        raise ValueError("train: the training split is empty")
    torch.use_deterministic_algorithms(True)
    torch.set_num_threads(tcfg.num_threads)
    torch.manual_seed(seed)
    if init is not None:
        model, dcfg, _ = load_checkpoint(init)
    else:
        model = HelipadNet(dcfg)
    if train_data.images.shape[1] != dcfg.input_size_px:
        raise ValueError(
            f"train: images are {train_data.images.shape[1]} px but the model input is {dcfg.input_size_px} px"
        )
    index_base = np.arange(len(train_data)) if index_base is None else np.asarray(index_base)
    centres_t, strides_t = cell_centres(dcfg.input_size_px)
    centres, strides = centres_t.numpy(), strides_t.numpy()
    peak = tcfg.finetune_lr if init is not None else tcfg.lr
    opt = torch.optim.AdamW(model.parameters(), lr=peak, weight_decay=tcfg.weight_decay)
    steps_per_epoch = math.ceil(len(train_data) / tcfg.batch_size)
    total, warmup = tcfg.epochs * steps_per_epoch, int(tcfg.warmup_epochs * steps_per_epoch)
    result, step, n_seen, t_train = TrainResult(model, dcfg), 0, 0, 0.0
    t_start = time.perf_counter()
    for epoch in range(tcfg.epochs):
        model.train()
        order = np.random.default_rng([seed, epoch, 0x0DE]).permutation(len(train_data))
        sums: dict[str, float] = {}
        t0 = time.perf_counter()
        bar = tqdm(
            range(steps_per_epoch), desc=f"epoch {epoch + 1}/{tcfg.epochs}", disable=not progress, leave=False
        )
        for b in bar:
            idx = order[b * tcfg.batch_size : (b + 1) * tcfg.batch_size]
            x, pos, tgt = _batch(
                train_data, idx, index_base, scale, brightness, seed, epoch, centres, strides, sensor, dcfg
            )
            for g in opt.param_groups:
                g["lr"] = _lr_at(step, total, warmup, peak)
            loss, parts = detection_loss(flatten_outputs(model(x)), pos, tgt, centres_t, strides_t)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            step += 1
            n_seen += len(idx)
            for k, v in parts.items():
                sums[k] = sums.get(k, 0.0) + v * len(idx)
            bar.set_postfix(loss=f"{parts['loss']:.3f}")
        t_train += time.perf_counter() - t0
        row = {"epoch": epoch + 1, **{k: v / len(train_data) for k, v in sums.items()}}
        if (epoch + 1) % tcfg.eval_every_epochs == 0 or epoch + 1 == tcfg.epochs:
            model.eval()
            row |= evaluate_split(
                Detector(model, dcfg), val_data, tcfg.eval_conf_threshold, tcfg.pr_conf_threshold
            )
            torch.set_num_threads(tcfg.num_threads)  # nothing may change it mid-run (determinism, speed)
        result.history.append(row)
        log.info("epoch %d: %s", epoch + 1, {k: round(v, 4) for k, v in row.items()})
    model.eval()
    result.images_per_s = n_seen / max(t_train, 1e-9)
    result.wall_time_s = time.perf_counter() - t_start
    return result


def save_result(result: TrainResult, path: str | Path, meta: dict) -> str:
    """Checkpoint the trained model with its history; returns weights_sha256."""
    return save_checkpoint(path, result.model, result.cfg, {**meta, "history": result.history})
