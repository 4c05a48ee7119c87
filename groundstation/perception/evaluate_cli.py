"""``python -m groundstation evaluate``: mAP50, mAP50-95 (pycocotools), precision, recall of a model."""

from __future__ import annotations

import argparse
import logging

from companion.perception import load_detector
from groundstation.perception.data import load_split
from groundstation.perception.jobs import METRIC_KEYS, write_report
from groundstation.perception.train import DEFAULT_TRAIN_CONFIG, evaluate_split, load_train_config


def evaluate_model(model: str, data: str, split: str = "val", config: str | None = str(DEFAULT_TRAIN_CONFIG)) -> dict:
    """Metrics of a checkpoint or ensemble directory on one split of a YOLO dataset."""
    tcfg = load_train_config(config)
    det = load_detector(model)
    size = det.cfg.input_size_px
    split_data = load_split(data, split, size)
    metrics = evaluate_split(det, split_data, tcfg.eval_conf_threshold, tcfg.pr_conf_threshold)
    return {**metrics, "model": str(model), "data": str(data), "split": split, "n_images": len(split_data),
            "n_boxes": int(sum(len(b) for b in split_data.boxes)), "pr_conf_threshold": tcfg.pr_conf_threshold}


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="groundstation evaluate", description=__doc__)
    p.add_argument("--model", required=True, help="checkpoint (.pt) or ensemble directory")
    p.add_argument("--data", required=True, help="YOLO dataset folder")
    p.add_argument("--split", default="val", choices=("train", "val"))
    p.add_argument("--report", default=None, help="write the metrics JSON here")
    p.add_argument("--config", default=str(DEFAULT_TRAIN_CONFIG), help="training config (thresholds)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    report = evaluate_model(args.model, args.data, args.split, args.config)
    write_report(report, args.report)
    print(" ".join(f"{k}={report[k]:.4f}" for k in METRIC_KEYS))
    return 0
