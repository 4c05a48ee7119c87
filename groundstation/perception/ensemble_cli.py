"""``python -m groundstation ensemble``: k models, each on k-1 of k disjoint subsets of the training split.

The training split is cut into k subsets by a seeded permutation; member j trains on every subset but
j, with seed ``seed + j``, and all are validated on the same val split. The output folder holds
``member_j.pt``, their reports, and ``ensemble.json``, which ``load_detector`` reads to fuse the
members and report the spread of their boxes (the epistemic uncertainty, as in the paper).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import numpy as np

from companion.perception import load_detector_config
from companion.perception.detector import ENSEMBLE_MANIFEST
from groundstation.dataset import yolo
from groundstation.perception.evaluate_cli import evaluate_model
from groundstation.perception.jobs import METRIC_KEYS, run_training, write_report
from groundstation.perception.train import DEFAULT_TRAIN_CONFIG, load_train_config

log = logging.getLogger(__name__)


def subset_indices(n: int, k: int, seed: int) -> list[np.ndarray]:
    """k disjoint sorted index arrays covering range(n) (sizes differ by at most one)."""
    if not 2 <= k <= n:
        raise ValueError(f"k must be in [2, n={n}], got {k}")
    perm = np.random.default_rng([seed, 0xE45]).permutation(n)
    return [np.sort(part) for part in np.array_split(perm, k)]


def train_ensemble(
    data: str | Path,
    out: str | Path,
    k: int,
    *,
    scale: float,
    brightness: float,
    seed: int,
    epochs: int | None = None,
    config: str = str(DEFAULT_TRAIN_CONFIG),
    init: str | None = None,
    input_size: int | None = None,
    progress: bool = True,
) -> dict:
    tcfg = load_train_config(config, {"epochs": epochs})
    dcfg = load_detector_config(overrides={"input_size_px": input_size})
    n_train = len(yolo.list_split(data, "train"))
    parts = subset_indices(n_train, k, seed)
    out = Path(out)
    members = []
    for j in range(k):
        idx = np.sort(np.concatenate([p for i, p in enumerate(parts) if i != j]))
        log.info("ensemble member %d/%d: %d of %d training images", j + 1, k, len(idx), n_train)
        rep = run_training(
            data,
            out,
            scale=scale,
            brightness=brightness,
            seed=seed + j,
            tcfg=tcfg,
            dcfg=dcfg,
            init=init,
            train_indices=idx,
            checkpoint_name=f"member_{j}.pt",
            progress=progress,
        )
        members.append(
            {
                "checkpoint": f"member_{j}.pt",
                "held_out_subset": j,
                **{m: rep[m] for m in METRIC_KEYS},
                "weights_sha256": rep["weights_sha256"],
            }
        )
    (out / ENSEMBLE_MANIFEST).write_text(
        json.dumps(
            {
                "members": [m["checkpoint"] for m in members],
                "k": k,
                "seed": seed,
                "scale": scale,
                "brightness": brightness,
            },
            indent=1,
        )
    )
    fused = evaluate_model(str(out), str(data), "val", config)
    return {
        **{m: fused[m] for m in METRIC_KEYS},
        "k": k,
        "members": members,
        "ensemble_dir": str(out.resolve()),
    }


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="groundstation ensemble", description=__doc__)
    p.add_argument("--data", required=True, help="YOLO dataset folder")
    p.add_argument("--k", type=int, default=5, help="number of members and subsets")
    p.add_argument("--out", required=True, help="ensemble folder")
    p.add_argument("--scale", type=float, default=0.5)
    p.add_argument("--brightness", type=float, default=0.4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=None)
    p.add_argument("--init", default=None, help="fine-tune every member from this checkpoint")
    p.add_argument("--input-size", type=int, default=None)
    p.add_argument("--config", default=str(DEFAULT_TRAIN_CONFIG))
    p.add_argument("--report", default=None)
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    report = train_ensemble(
        args.data,
        args.out,
        args.k,
        scale=args.scale,
        brightness=args.brightness,
        seed=args.seed,
        epochs=args.epochs,
        config=args.config,
        init=args.init,
        input_size=args.input_size,
        progress=not args.no_progress,
    )
    write_report(report, args.report)
    print(" ".join(f"{k}={report[k]:.4f}" for k in METRIC_KEYS) + f" members={args.k}")
    return 0
