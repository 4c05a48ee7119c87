"""``python -m groundstation evaluate``: mAP50, mAP50-95 (pycocotools), precision, recall of a model."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path

from companion.perception import load_detector
from groundstation.perception.data import load_split
from groundstation.perception.jobs import METRIC_KEYS, write_report
from groundstation.perception.plots import plot_sitl_recall
from groundstation.perception.train import DEFAULT_TRAIN_CONFIG, evaluate_split, load_train_config
from msgs.cli import UsageError


def evaluate_model(
    model: str, data: str, split: str = "val", config: str | None = str(DEFAULT_TRAIN_CONFIG)
) -> dict:
    """Metrics of a checkpoint or ensemble directory on one split of a YOLO dataset."""
    tcfg = load_train_config(config)
    det = load_detector(model)
    size = det.cfg.input_size_px
    split_data = load_split(data, split, size)
    metrics = evaluate_split(det, split_data, tcfg.eval_conf_threshold, tcfg.pr_conf_threshold)
    return {
        **metrics,
        "model": str(model),
        "data": str(data),
        "split": split,
        "n_images": len(split_data),
        "n_boxes": int(sum(len(b) for b in split_data.boxes)),
        "pr_conf_threshold": tcfg.pr_conf_threshold,
    }


def evaluate_sitl(
    model: str,
    conditions: str,
    frames_per_band: int,
    seed: int,
    world_seed: int | None,
    search_tiles: int = 1,
    search_conf: float | None = None,
    integrate_frames: int = 0,
    size_gate: bool = False,
    conf_sweep: tuple[float, ...] = (),
    companion: bool = False,
    pad_hint: tuple[float, ...] | None = None,
    merge: bool = True,
) -> dict:
    """Score SITL frames per condition and band (see sitl_frames) and print the recall, precision and
    confidence tables; returns the report's ``sitl_frames`` and ``world_seed``."""
    from groundstation.perception.sitl_frames import evaluate_on_sitl_frames, format_sweep, format_table
    from sitl.world import load_world_config

    conds = [c.strip() for c in conditions.split(",") if c.strip()]
    if companion and (search_tiles > 1 or search_conf is not None):
        raise UsageError(
            "--companion-view",
            True,
            "without --search-tiles/--search-conf",
            "it runs the companion's own search step",
        )
    if pad_hint is not None and not companion:
        raise UsageError("--pad-hint", ",".join(f"{v:g}" for v in pad_hint), "with --companion-view",
                         "the hint gates what the companion's tracker is given")  # fmt: skip
    if not merge and not companion:
        raise UsageError("--no-merge", True, "with --companion-view",
                         "only the companion merges the boxes of one pad")  # fmt: skip
    det = load_detector(model)
    if search_tiles > 1:
        from companion.perception.tiled import TiledDetector

        det = TiledDetector(det, search_tiles, conf_threshold=search_conf)
    floor = getattr(det, "conf_threshold", det.cfg.conf_threshold)
    if companion:
        from companion.perception.pad_hint import PadHint
        from groundstation.perception.sitl_frames import companion_view

        hint = None if pad_hint is None else PadHint(*pad_hint)
        det = companion_view(det, hint, merge)
        if det.search is not None:
            floor = min(floor, det.search.conf_threshold)
        size_gate = True
    if conf_sweep and min(conf_sweep) < floor:
        raise UsageError(
            "--conf-sweep",
            min(conf_sweep),
            f"floors at or above the detector's own score floor {floor:g}",
            "below it, detections were never kept",
        )
    sitl = evaluate_on_sitl_frames(
        det,
        conds,
        frames_per_band,
        seed,
        world_seed=world_seed,
        integrate_frames=integrate_frames,
        size_gate=size_gate,
        conf_sweep=conf_sweep,
    )
    layout = load_world_config().seed if world_seed is None else world_seed
    tiled = f", search tiling {search_tiles}x{search_tiles} + whole frame" if search_tiles > 1 else ""
    held = f", dark frames integrated over {integrate_frames}" if integrate_frames > 1 else ""
    gate = ", the companion's pad-size gate" if size_gate else ""
    if companion:
        gate = f", the companion's view (search step on {det.searched} of {det.frames} frames, size gate"
        if det.hint is not None:
            h = det.hint
            gate += f", pad hint ({h.north_m:g}, {h.east_m:g}) m +- {h.radius_m:g} m + {h.radius_per_m:g} m "
            gate += f"per m of height: {det.hint_rejected} "
            gate += "detections ignored"
        gate += f", {det.merged} boxes merged into another of the same pad" if det.merge else ", no merging"
        gate += ")"
    print(
        f"SITL frames, town layout {layout}, {frames_per_band} frames per band, seed {seed}{tiled}{held}{gate}"
    )
    keys = (
        "recall",
        "precision",
        "false_per_frame",
        "false_on_pad_per_frame",
        "false_on_distractor_per_frame",
    )
    for key in (*keys, "mean_confidence"):
        print(format_table(sitl, key, probe=key == "mean_confidence") + "\n")
    if conf_sweep:
        print(format_sweep(sitl))
    return {
        "sitl_frames": sitl,
        "world_seed": layout,
        "sitl_seed": seed,
        "sitl_frames_per_band": frames_per_band,
        "search_tiles": search_tiles,
        "search_conf": search_conf,
        "integrate_frames": integrate_frames,
        "size_gate": size_gate,
        "conf_sweep": list(conf_sweep),
        "companion_view": companion,
        **({"searched_frames": det.searched, "frames": det.frames} if companion else {}),
        "pad_hint": None if pad_hint is None else list(pad_hint),
        **({"hint_rejected": det.hint_rejected} if pad_hint is not None else {}),
        **(
            {"merge": None if det.merge is None else list(det.merge), "merged": det.merged}
            if companion
            else {}
        ),
    }


def parse_pad_hint(text: str) -> tuple[float, float, float, float]:
    """``N,E``, ``N,E,R`` or ``N,E,R,G`` (metres; G metres per metre of height) -> (north, east, radius at
    the ground, growth); R and G default to the companion's ``pad_hint_radius_m`` and ``pad_hint_radius_per_m``."""
    from companion.config import DetectorConfig as CompanionDetectorConfig

    allowed = "N,E or N,E,R or N,E,R,G: metres, R > 0, G >= 0 (metres per metre of height)"
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError("--pad-hint", text, allowed) from None
    d = CompanionDetectorConfig()
    defaults = [d.pad_hint_radius_m, d.pad_hint_radius_per_m]
    if 2 <= len(values) < 4:
        values += defaults[len(values) - 2 :]
    if len(values) != 4 or not values[2] > 0 or values[3] < 0 or not all(map(math.isfinite, values)):
        raise UsageError("--pad-hint", text, allowed)
    return values[0], values[1], values[2], values[3]


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="groundstation evaluate", description=__doc__)
    p.add_argument("--model", required=True, help="checkpoint (.pt) or ensemble directory")
    p.add_argument("--data", default=None, help="YOLO dataset folder (mAP, precision, recall)")
    p.add_argument("--sitl", default=None, help="comma-separated SITL camera conditions to score frames of")
    p.add_argument("--sitl-frames-per-band", type=int, default=6, help="SITL frames per altitude band")
    p.add_argument("--seed", type=int, default=0, help="seed of the SITL poses and sensor noise")
    p.add_argument(
        "--world-seed",
        type=int,
        default=None,
        help="layout seed of the SITL town (default: configs/world.yaml's); another one is a held-out town",
    )
    p.add_argument(
        "--plot", default=None, help="recall-vs-altitude figure (default: beside --report, .recall.png)"
    )
    p.add_argument(
        "--search-tiles",
        type=int,
        default=1,
        help="SITL frames: N > 1 adds N x N overlapping crops to the whole frame (the acquisition search step)",
    )
    p.add_argument(
        "--search-conf",
        type=float,
        default=None,
        help="score floor of the search step (default: the model's)",
    )
    p.add_argument(
        "--integrate-frames",
        type=int,
        default=0,
        help="SITL frames: hold each pose for N camera frames and detect on the companion's dark-frame "
        "integration of them (odd N; 0 = single frames)",
    )
    p.add_argument(
        "--size-gate",
        action="store_true",
        help="SITL frames: score only the detections the companion's pad-size gate keeps at the frame's "
        "height (detector.pad_side_m, size_gate_ratio; what its tracker is given)",
    )
    p.add_argument(
        "--companion-view",
        action="store_true",
        help="SITL frames: score what the companion's tracker is given: the plain detector, gated, where it "
        "finds a box of at least detector.search_below_px, else the companion's search step, gated",
    )
    p.add_argument(
        "--conf-sweep",
        default="",
        help="SITL frames: comma-separated score floors (each at or above the model's threshold) at which "
        "to score the same detections again: recall per band and precision against the floor",
    )
    p.add_argument(
        "--pad-hint",
        default=None,
        metavar="N,E[,R[,G]]",
        help="with --companion-view: the companion is told the pad lies within R + G x height m (default: the "
        "companion's detector.pad_hint_radius_m, pad_hint_radius_per_m) of (N, E) m in local NED (the town's "
        "pad is at home, 0,0)",
    )
    p.add_argument(
        "--no-merge",
        action="store_true",
        help="with --companion-view: leave the boxes of one pad unmerged (detector.merge_iou, "
        "merge_nested_ios off), to see what merging them does",
    )
    p.add_argument("--split", default="val", choices=("train", "val"))
    p.add_argument("--report", default=None, help="write the metrics JSON here")
    p.add_argument("--config", default=str(DEFAULT_TRAIN_CONFIG), help="training config (thresholds)")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.data is None and args.sitl is None:
        p.error("give --data, --sitl or both")
    sweep_allowed = "comma-separated score floors in [0, 1]"
    try:
        sweep = tuple(sorted({float(v) for v in args.conf_sweep.split(",") if v.strip()}))
    except ValueError:
        raise UsageError("--conf-sweep", args.conf_sweep, sweep_allowed) from None
    if any(not 0.0 <= t <= 1.0 for t in sweep):
        raise UsageError("--conf-sweep", args.conf_sweep, sweep_allowed)
    hint = None if args.pad_hint is None else parse_pad_hint(args.pad_hint)
    report: dict = {"model": args.model}
    if args.data is not None:
        report = evaluate_model(args.model, args.data, args.split, args.config)
        print(" ".join(f"{k}={report[k]:.4f}" for k in METRIC_KEYS))
    if args.sitl is not None:
        report |= evaluate_sitl(
            args.model,
            args.sitl,
            args.sitl_frames_per_band,
            args.seed,
            args.world_seed,
            args.search_tiles,
            args.search_conf,
            args.integrate_frames,
            args.size_gate,
            sweep,
            args.companion_view,
            hint,
            not args.no_merge,
        )
        plot = args.plot or (str(Path(args.report).with_suffix(".recall.png")) if args.report else None)
        if plot:
            plot_sitl_recall(
                report["sitl_frames"], plot, f"{Path(args.model).name}, town layout {report['world_seed']}"
            )
    write_report(report, args.report)
    return 0
