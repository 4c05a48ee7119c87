"""``python -m groundstation make-model`` (``make model``): reproduce ``models/helipad.pt`` deterministically.

Recipe: synthesise ``--n`` HelipadCat-like satellite tiles and ``--n`` approach tiles (``--data-seed``;
the approach view's ground sample distances are those of 20-120 m through a 90 deg lens), merge them
(satellite first, as ``dataset merge``), then train from scratch with YOLO's default augmentation gains
(scale 0.5, brightness/hsv_v 0.4, the paper's baseline before BO) and no sensor effects, seed 0,
``--epochs`` 12. Same recipe on the same software and thread count -> the same ``weights_sha256`` (see the
report beside the model). ``--view satellite --epochs 24`` is the recipe of the satellite-only base
``models/helipad_satellite.pt``, the base of the published experiments (experiments/paper3).
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
from pathlib import Path

import torch

from companion.perception import load_checkpoint, load_detector
from groundstation.dataset.merge import merge_datasets
from groundstation.dataset.synth import GENERATOR_VERSIONS, View, generate_dataset
from groundstation.perception.jobs import METRIC_KEYS, run_training
from groundstation.perception.sitl_frames import format_table
from groundstation.perception.train import load_train_config
from msgs.cli import UsageError

log = logging.getLogger(__name__)
REPO = Path(__file__).resolve().parents[2]
DEFAULT_N_TILES = 1500
DEFAULT_EPOCHS = 12
# The views of the shipped model's tiles, merged in this order.
DEFAULT_VIEWS = (View.SATELLITE, View.APPROACH)
BASELINE_SCALE = 0.5  # YOLOv8 default `scale`
BASELINE_BRIGHTNESS = 0.4  # YOLOv8 default `hsv_v`
SITL_CONDITIONS = ["day", "dusk", "rain", "fog", "night", "night_rain"]


def ensure_synth(root: Path, n: int, seed: int, view: View | str = View.SATELLITE) -> None:
    """Generate the dataset unless ``root`` already holds this exact recipe."""
    meta = root / "meta.json"
    if meta.is_file():
        m = json.loads(meta.read_text())
        if (m.get("generator"), m.get("n"), m.get("seed")) == (GENERATOR_VERSIONS[View(view)], n, seed):
            log.info("reusing synthetic dataset %s", root)
            return
        shutil.rmtree(root)
    generate_dataset(root, n, seed, view=view)


def sitl_tables(model: Path, frames_per_band: int, world_seeds: list[int]) -> dict:
    """SITL-frame figures (groundstation evaluate --sitl, every condition) per town layout."""
    from groundstation.perception.sitl_frames import evaluate_on_sitl_frames

    det = load_detector(model)
    out = {
        str(ws): evaluate_on_sitl_frames(det, SITL_CONDITIONS, frames_per_band, 0, world_seed=ws)
        for ws in world_seeds
    }
    torch.set_num_threads(load_train_config().num_threads)
    return out


def _rel(path: Path) -> str:
    """Paths in the shipped report relative to the repo, so that it reads the same on every machine."""
    try:
        return str(path.resolve().relative_to(REPO))
    except ValueError:
        return str(path.resolve())


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="groundstation make-model", description=__doc__)
    p.add_argument("--n", type=int, default=DEFAULT_N_TILES, help="synthetic tiles to generate")
    p.add_argument("--data-seed", type=int, default=0, help="seed of the synthetic dataset")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--epochs", type=int, default=DEFAULT_EPOCHS, help="training epochs")
    p.add_argument("--work", default=str(REPO / "out" / "make-model"), help="folder for the dataset and run")
    p.add_argument("--out", default=str(REPO / "models" / "helipad.pt"), help="where the shipped model goes")
    p.add_argument(
        "--view",
        default=",".join(v.value for v in DEFAULT_VIEWS),
        help="synthetic tiles' view (dataset synth --view), or several comma-separated ("
        "'satellite,approach': --n tiles of each, merged as by dataset merge, in that order)",
    )
    p.add_argument(
        "--sitl-frames-per-band",
        type=int,
        default=40,
        help="SITL frames per band for the before/after table in the report (0: skip)",
    )
    p.add_argument("--sitl-world-seeds", default="7,11", help="town layouts of that table")
    args = p.parse_args(argv)
    allowed = ", ".join(v.value for v in View) + "; one or more, each once, comma-separated"
    try:
        views = [View(v.strip()) for v in args.view.split(",") if v.strip()]
    except ValueError:
        raise UsageError("--view", args.view, allowed) from None
    if not views or len(set(views)) != len(views):
        raise UsageError("--view", args.view, allowed)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    work = Path(args.work)
    out = Path(args.out)
    seeds = [int(v) for v in args.sitl_world_seeds.split(",") if v.strip()]
    before = None
    if args.sitl_frames_per_band > 0 and out.is_file():
        before = {
            "weights_sha256": load_checkpoint(out)[2].get("weights_sha256"),
            "sitl_frames": sitl_tables(out, args.sitl_frames_per_band, seeds),
        }
    parts = []
    for view in views:
        parts.append(
            work
            / (f"synth_n{args.n}_s{args.data_seed}" + ("" if view == View.SATELLITE else f"_{view.value}"))
        )
        ensure_synth(parts[-1], args.n, args.data_seed, view)
    data = parts[0]
    if len(parts) > 1:
        data = work / ("merged_" + "_".join(v.value for v in views) + f"_n{args.n}_s{args.data_seed}")
        shutil.rmtree(data, ignore_errors=True)  # rebuilt from the parts each time: links are cheap
        merge_datasets(parts, data)
    tcfg = load_train_config(overrides={"epochs": args.epochs})
    report = run_training(
        data,
        work / "run",
        scale=BASELINE_SCALE,
        brightness=BASELINE_BRIGHTNESS,
        seed=args.seed,
        tcfg=tcfg,
        checkpoint_name="helipad.pt",
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(work / "run" / "helipad.pt", out)
    shutil.copyfile(work / "run" / "helipad.curves.png", out.with_suffix(".curves.png"))
    report = {
        **report,
        "checkpoint": _rel(out),
        "recipe": {
            "command": "python -m groundstation make-model " + " ".join(argv),
            "n_tiles": args.n,
            "data_seed": args.data_seed,
            "view": ",".join(v.value for v in views),
        },
    }
    report["data"] = _rel(data)
    if args.sitl_frames_per_band > 0:
        after = {
            "weights_sha256": report["weights_sha256"],
            "sitl_frames": sitl_tables(out, args.sitl_frames_per_band, seeds),
        }
        report["sitl_frames"] = {
            "frames_per_band": args.sitl_frames_per_band,
            "seed": 0,
            "before": before,
            "after": after,
        }
        for ws in seeds:
            for when, run in (("before", before), ("after", after)):
                if run is not None:
                    print(
                        f"{when}, town layout {ws}:\n"
                        + format_table(run["sitl_frames"][str(ws)], "recall", probe=True)
                    )
    out.with_suffix(".report.json").write_text(json.dumps(report, indent=1))
    print(
        " ".join(f"{k}={report[k]:.4f}" for k in METRIC_KEYS) + f" weights_sha256={report['weights_sha256']}"
    )
    return 0
