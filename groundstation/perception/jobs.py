"""One training job, as the CLI, the ensemble and make-model run it: data -> checkpoint + report + curves."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from companion.perception import DetectorConfig, load_detector_config
from groundstation.numerics import numerics_record
from groundstation.perception.data import load_split
from groundstation.perception.plots import plot_history
from groundstation.perception.sensor_augment import SensorAugment
from groundstation.perception.train import TrainConfig, load_train_config, save_result, train

log = logging.getLogger(__name__)
METRIC_KEYS = ("map50", "map50_95", "precision", "recall")


def run_training(
    data_dir: str | Path,
    out_dir: str | Path,
    *,
    scale: float,
    brightness: float,
    seed: int,
    tcfg: TrainConfig | None = None,
    dcfg: DetectorConfig | None = None,
    init: str | Path | None = None,
    train_indices: np.ndarray | None = None,
    checkpoint_name: str = "model.pt",
    progress: bool = True,
    sensor: SensorAugment | None = None,
) -> dict:
    """Train and write ``out_dir/{checkpoint_name}``, its ``.report.json`` and ``.curves.png``; returns the report."""
    if not (0.0 <= scale <= 1.0 and 0.0 <= brightness <= 1.0):
        raise ValueError(
            f"scale and brightness must lie in [0, 1], got scale={scale}, brightness={brightness}"
        )
    tcfg = tcfg or load_train_config()
    dcfg = dcfg or load_detector_config()
    if init is not None:
        from companion.perception import load_checkpoint

        dcfg = load_checkpoint(init)[1]
    tr_all = load_split(data_dir, "train", dcfg.input_size_px)
    va = load_split(data_dir, "val", dcfg.input_size_px)
    tr = tr_all if train_indices is None else tr_all.subset(train_indices)
    result = train(
        tr,
        va,
        scale=scale,
        brightness=brightness,
        seed=seed,
        tcfg=tcfg,
        dcfg=dcfg,
        init=init,
        index_base=None if train_indices is None else np.asarray(train_indices),
        progress=progress,
        sensor=sensor,
    )
    out = Path(out_dir)
    ckpt = out / checkpoint_name
    params = {
        "scale": scale,
        "brightness": brightness,
        "seed": seed,
        "epochs": tcfg.epochs,
        "init": str(init) if init else None,
        "data": str(Path(data_dir).resolve()),
    }
    if sensor is not None and sensor.active:  # absent for the base recipe, so its checkpoint is unchanged
        params["sensor"] = sensor.as_dict()
    digest = save_result(result, ckpt, {"params": params})
    final = next(h for h in reversed(result.history) if "map50" in h)
    report = {
        **{k: final[k] for k in METRIC_KEYS},
        "weights_sha256": digest,
        "checkpoint": str(ckpt.resolve()),
        **params,
        "n_train": len(tr),
        "n_val": len(va),
        "images_per_s": result.images_per_s,
        "wall_time_s": result.wall_time_s,
        "train_config": tcfg.model_dump(mode="json"),
        "numerics": numerics_record(),  # the CPU kernel path: weights are bit-identical only on the same one
        "history": result.history,
    }
    stem = ckpt.with_suffix("")
    plot_history(
        result.history, f"{stem}.curves.png", f"scale={scale:.2f} brightness={brightness:.2f} seed={seed}"
    )
    Path(f"{stem}.report.json").write_text(json.dumps(report, indent=1))
    log.info(
        "trained %s: mAP50 %.3f mAP50-95 %.3f sha %s", ckpt, report["map50"], report["map50_95"], digest[:12]
    )
    return report


def write_report(report: dict, path: str | Path | None) -> None:
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(report, indent=1))
