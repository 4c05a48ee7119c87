"""``python -m groundstation train``: train or fine-tune the detector with the two BO knobs."""

from __future__ import annotations

import argparse
import logging

from companion.perception import load_detector_config
from groundstation.perception.jobs import METRIC_KEYS, run_training, write_report
from groundstation.perception.sensor_augment import EFFECTS, SensorAugment
from groundstation.perception.train import DEFAULT_TRAIN_CONFIG, load_train_config


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="groundstation train", description=__doc__)
    p.add_argument("--data", required=True, help="YOLO dataset folder (images/, labels/)")
    p.add_argument(
        "--scale", type=float, required=True, help="resize gain range S: gain in [1-S, 1+S], S in [0,1]"
    )
    p.add_argument(
        "--brightness", type=float, required=True, help="HSV value gain range B: [1-B, 1+B], B in [0,1]"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation, batch order and augmentation")
    p.add_argument("--epochs", type=int, default=None, help="override configs/train.yaml epochs")
    p.add_argument("--batch-size", type=int, default=None, help="override configs/train.yaml batch_size")
    p.add_argument("--init", default=None, help="checkpoint to fine-tune from")
    p.add_argument(
        "--out", required=True, help="output folder (model.pt, model.report.json, model.curves.png)"
    )
    p.add_argument("--report", default=None, help="also write the report JSON here")
    p.add_argument("--config", default=str(DEFAULT_TRAIN_CONFIG), help="training config YAML")
    p.add_argument("--detector-config", default=None, help="detector config YAML for a new model")
    p.add_argument("--input-size", type=int, default=None, help="override the network input size, px")
    for name in EFFECTS:
        p.add_argument(
            f"--{name.replace('_', '-')}",
            type=float,
            default=0.0,
            help=f"sensor augmentation strength in [0, 1] ({name}; 0 = off, see sensor_augment)",
        )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    tcfg = load_train_config(args.config, {"epochs": args.epochs, "batch_size": args.batch_size})
    dkw = {"path": args.detector_config} if args.detector_config else {}
    dcfg = load_detector_config(**dkw, overrides={"input_size_px": args.input_size})
    report = run_training(
        args.data,
        args.out,
        scale=args.scale,
        brightness=args.brightness,
        seed=args.seed,
        tcfg=tcfg,
        dcfg=dcfg,
        init=args.init,
        progress=not args.no_progress,
        sensor=SensorAugment(**{n: getattr(args, n) for n in EFFECTS}),
    )
    write_report(report, args.report)
    print(
        " ".join(f"{k}={report[k]:.4f}" for k in METRIC_KEYS) + f" weights_sha256={report['weights_sha256']}"
    )
    return 0
