"""``python -m groundstation make-model`` (``make model``): reproduce ``models/helipad.pt`` deterministically.

Recipe: synthesise the HelipadCat-like dataset (``--n`` tiles, ``--data-seed``), then train from
scratch with YOLO's default augmentation gains (scale 0.5, brightness/hsv_v 0.4, the paper's
baseline before BO), seed 0, the epochs of configs/train.yaml unless ``--epochs``. Same recipe on
the same software and thread count -> the same ``weights_sha256`` (see the report beside the model).
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
from pathlib import Path

from groundstation.dataset.synth import GENERATOR_VERSION, generate_dataset
from groundstation.perception.jobs import METRIC_KEYS, run_training
from groundstation.perception.train import load_train_config

log = logging.getLogger(__name__)
REPO = Path(__file__).resolve().parents[2]
DEFAULT_N_TILES = 1500
DEFAULT_EPOCHS = 24
BASELINE_SCALE = 0.5  # YOLOv8 default `scale`
BASELINE_BRIGHTNESS = 0.4  # YOLOv8 default `hsv_v`


def ensure_synth(root: Path, n: int, seed: int) -> None:
    """Generate the dataset unless ``root`` already holds this exact recipe."""
    meta = root / "meta.json"
    if meta.is_file():
        m = json.loads(meta.read_text())
        if (m.get("generator"), m.get("n"), m.get("seed")) == (GENERATOR_VERSION, n, seed):
            log.info("reusing synthetic dataset %s", root)
            return
        shutil.rmtree(root)
    generate_dataset(root, n, seed)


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
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    work = Path(args.work)
    data = work / f"synth_n{args.n}_s{args.data_seed}"
    ensure_synth(data, args.n, args.data_seed)
    tcfg = load_train_config(overrides={"epochs": args.epochs})
    report = run_training(data, work / "run", scale=BASELINE_SCALE, brightness=BASELINE_BRIGHTNESS, seed=args.seed,
                          tcfg=tcfg, checkpoint_name="helipad.pt")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(work / "run" / "helipad.pt", out)
    shutil.copyfile(work / "run" / "helipad.curves.png", out.with_suffix(".curves.png"))
    report = {**report, "checkpoint": _rel(out), "recipe": {"command": "python -m groundstation make-model " + " ".join(argv),
              "n_tiles": args.n, "data_seed": args.data_seed}}
    report["data"] = _rel(data)
    out.with_suffix(".report.json").write_text(json.dumps(report, indent=1))
    print(" ".join(f"{k}={report[k]:.4f}" for k in METRIC_KEYS) + f" weights_sha256={report['weights_sha256']}")
    return 0
