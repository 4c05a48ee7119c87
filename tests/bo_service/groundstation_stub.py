"""A stand-in ground station for testing the BO job runner's subprocess and idempotency logic.

It is not a model of groundstation: it speaks only interface 6's command lines and report files
(``train`` writes a checkpoint and ``train.json``; ``campaign`` writes ``success_rate``, ``ci95``,
``trials``...), appends one line per invocation to ``$BO_STUB_CALLS`` so tests can count reruns, and
fails on request: ``$BO_STUB_FAIL`` = ``campaign:<condition>`` exits 3 once for that campaign (a
marker file next to the calls log remembers it failed), ``train:torn`` leaves a half-written report.
Success per trial is a seeded draw with probability ``0.9 - |scale - 0.7| - |brightness - 0.6|``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np


def _log_call(argv: list[str]) -> None:
    calls = os.environ.get("BO_STUB_CALLS")
    if calls:
        with open(calls, "a") as fh:
            fh.write(json.dumps(argv) + "\n")


def _fail_once(what: str) -> bool:
    if os.environ.get("BO_STUB_FAIL") != what:
        return False
    marker = Path(os.environ["BO_STUB_CALLS"]).with_suffix(".failed_" + what.replace(":", "_"))
    if marker.exists():
        return False
    marker.touch()
    return True


def train(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    for flag in ("--data", "--init", "--out", "--report"):
        p.add_argument(flag, required=True)
    p.add_argument("--scale", type=float, required=True)
    p.add_argument("--brightness", type=float, required=True)
    p.add_argument("--seed", type=int, required=True)
    a, _unknown = p.parse_known_args(argv)  # e.g. --no-progress, --workers
    if not Path(a.init).is_file():
        print(f"init checkpoint {a.init} not found", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / "model.pt"
    ckpt.write_text(json.dumps({"scale": a.scale, "brightness": a.brightness, "seed": a.seed}))
    report = {
        "map50": 0.5,
        "map50_95": 0.3,
        "precision": 0.6,
        "recall": 0.5,
        "weights_sha256": "0" * 64,
        "checkpoint": str(ckpt),
        # the kernel path record groundstation.numerics writes (one fixed path: this stub's "training")
        "numerics": {
            "machine": "x86_64",
            "cpu": "stub",
            "env": {},
            "torch": "stub",
            "torch_cpu_capability": "STUB",
            "torch_threads": 1,
        },
    }
    text = json.dumps(report)
    if _fail_once("train:torn"):
        Path(a.report).write_text(text[: len(text) // 2])
        return 9
    Path(a.report).write_text(text)
    return 0


def campaign(argv: list[str]) -> int:
    p = argparse.ArgumentParser()
    for flag in ("--model", "--condition", "--report"):
        p.add_argument(flag, required=True)
    p.add_argument("--trials", type=int, required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--out", default=None)
    a, _unknown = p.parse_known_args(argv)  # e.g. --no-progress, --workers
    if _fail_once(f"campaign:{a.condition}"):
        print(f"simulated crash in campaign {a.condition}", file=sys.stderr)
        return 3
    model = json.loads(Path(a.model).read_text()) if Path(a.model).stat().st_size else {}
    s, b = model.get("scale", 0.0), model.get("brightness", 0.0)
    rate = float(
        np.clip(0.9 - abs(s - 0.7) - abs(b - 0.6) - (0.2 if a.condition == "night" else 0.0), 0.0, 1.0)
    )
    rng = np.random.default_rng([a.seed, sum(map(ord, a.condition))])
    wins = rng.random(a.trials) < rate
    trials = [{"trial": i, "success": bool(w), "start_ned_m": [1.0, 2.0, -50.0]} for i, w in enumerate(wins)]
    report = {
        "success_rate": float(wins.mean()),
        "ci95": [0.0, 1.0],
        "trials": trials,
        "sim_time_s": 12.5 * a.trials,
        "wall_time_s": 0.01,
        "speedup": 1000.0,
    }
    Path(a.report).write_text(json.dumps(report))
    return 0


def main() -> int:
    _log_call(sys.argv[1:])
    command, rest = sys.argv[1], sys.argv[2:]
    return {"train": train, "campaign": campaign}[command](rest)


if __name__ == "__main__":
    sys.exit(main())
