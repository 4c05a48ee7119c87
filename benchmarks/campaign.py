"""Campaign throughput with the full process stack: sim time, wall time and speedup, 1 and 2 workers.

Runs ``python -m groundstation campaign`` as a subprocess (what the BO service does) for a 10-trial
day campaign with 1 worker (the baseline) and again with 2 workers, and reports each run's
``sim_time_s``, ``wall_time_s``, ``speedup`` (sim/wall; target >= 5x on 2 cores), the 2-worker
wall-time ratio against the baseline, and whether both runs gave the same per-trial results.

    .venv/bin/python benchmarks/campaign.py [--trials 10] [--seed 0] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WALL_KEYS = ("wall_time_s", "worker")


def run_campaign(workers: int, args: argparse.Namespace, out: Path) -> dict:
    report = out / f"w{workers}" / "report.json"
    cmd = [
        sys.executable, "-m", "groundstation", "campaign", "--trials", str(args.trials), "--condition",
        args.condition, "--seed", str(args.seed), "--model", args.model, "--workers", str(workers),
        "--out", str(out / f"w{workers}"), "--report", str(report), "--no-progress",
    ]
    t0 = time.monotonic()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=args.timeout_s)
    elapsed = time.monotonic() - t0
    if proc.returncode != 0:
        sys.exit(f"campaign with {workers} worker(s) failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    rep = json.loads(report.read_text())
    rep["process_wall_s"] = elapsed
    return rep


def _rows(rep: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in WALL_KEYS} for r in rep["trials"]]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--condition", default="day")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", default="models/helipad.pt")
    ap.add_argument("--timeout-s", type=float, default=3600.0)
    ap.add_argument("--out", help="keep the campaign folders here (default: a temporary folder)")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        pinned = out / "model.pt"  # both runs use the same bytes even if the shipped model is rebuilt meanwhile
        shutil.copyfile(ROOT / args.model, pinned)
        args.model = str(pinned)
        one = run_campaign(1, args, out)
        two = run_campaign(2, args, out)
    res = {
        "trials": args.trials, "condition": args.condition, "seed": args.seed,
        "baseline_1_worker": {k: one[k] for k in ("sim_time_s", "wall_time_s", "speedup", "success_rate")},
        "two_workers": {k: two[k] for k in ("sim_time_s", "wall_time_s", "speedup", "success_rate")},
        "two_worker_wall_ratio": two["wall_time_s"] / one["wall_time_s"],
        "same_trials_1_vs_2_workers": _rows(one) == _rows(two),
        "speedup_target": 5.0,
    }
    for name in ("baseline_1_worker", "two_workers"):
        r = res[name]
        print(f"{name:18s} sim {r['sim_time_s']:8.1f} s  wall {r['wall_time_s']:7.1f} s  "
              f"speedup {r['speedup']:5.1f}x  success {r['success_rate']:.0%}")
    print(f"2 workers / 1 worker wall time: {res['two_worker_wall_ratio']:.2f}; "
          f"same per-trial results: {res['same_trials_1_vs_2_workers']}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
