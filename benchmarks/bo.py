"""BO service cost: optimiser overhead per iteration against the job it schedules.

1. Overhead (always): the time to plan one GP-UCB suggestion from n = 5, 10, 20, 35 observations (one
   GP fit with hyper-parameter restarts plus the UCB maximisation, as ``run`` does per iteration), the
   time to journal one evaluation (write + fsync) and to rebuild a study of 35 from its journal.
2. The baseline job (unless ``--no-real``): one real iteration, i.e. a 1-evaluation landing study
   through ``python -m groundstation train`` (fine-tune from the base model) and a ``campaign`` of
   ``--trials`` trials, timed from the journal. The ratio printed is overhead / job time.
   Needs the base model and the dataset; if either is missing the real part is reported as skipped.

    .venv/bin/python benchmarks/bo.py [--no-real] [--trials 10] [--data data/synth] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bo_service.config import load_study_config  # noqa: E402
from bo_service.journal import StudyStore  # noqa: E402
from bo_service.objectives import synthetic_job  # noqa: E402
from bo_service.optimiser import Observation, plan_batch  # noqa: E402
from bo_service.runner import run_study  # noqa: E402


def _observations(cfg, n: int) -> list[Observation]:
    """n seeded random points scored by the noisy synthetic objective (what a study of n holds)."""
    random_cfg = cfg.model_copy(update={"init_points": n, "workers": n})
    obs = []
    for s in plan_batch(random_cfg, 0, []):
        res = synthetic_job(cfg, s.params, s.index + 1)
        obs.append(Observation(s.params, res["day"].success_rate, 0.02))
    return obs


def overhead(repeats: int) -> dict:
    cfg = load_study_config(None, {"objective": "synthetic", "synthetic.noise": "binomial", "init_points": 5})
    out = {}
    for n in (5, 10, 20, 35):
        obs = _observations(cfg, n)
        ucb_cfg = cfg.model_copy(update={"init_points": n})
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            plan_batch(ucb_cfg, n, obs)
            times.append(time.perf_counter() - t0)
        out[f"suggest_s_n{n}"] = statistics.median(times)
    with tempfile.TemporaryDirectory(prefix="bench_bo_") as tmp:
        run_study(Path(tmp) / "s", None, {"objective": "synthetic", "iterations": 30, "baseline": False})
        study = StudyStore(Path(tmp) / "s")
        t0 = time.perf_counter()
        rec = study.read().ordered_evals()[-1]
        out["journal_rebuild_s_35"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        for k in range(20):
            study.append({**rec, "index": 10_000 + k})
        out["journal_append_fsync_s"] = (time.perf_counter() - t0) / 20
    return out


def real_iteration(args: argparse.Namespace) -> dict:
    missing = [p for p in (args.init_model, args.data) if not (ROOT / p).exists()]
    if missing:
        return {"skipped": f"missing {', '.join(missing)}"}
    over = {
        "objective": "landing", "conditions": [args.condition], "trials": args.trials, "seed": args.seed,
        "init_points": 1, "iterations": 0, "baseline": False, "landing.data": args.data,
        "landing.init_model": args.init_model,
        "landing.train_extra_args": ["--no-progress", *args.train_arg],
        "landing.campaign_extra_args": ["--no-progress", *args.campaign_arg],
    }  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="bench_bo_real_") as tmp:
        t0 = time.perf_counter()
        run_study(Path(tmp) / "s", None, over)
        wall = time.perf_counter() - t0
        rec = StudyStore(Path(tmp) / "s").read().ordered_evals()[0]
    cond = rec["conditions"][args.condition]
    return {
        "iteration_wall_s": wall,
        "train_s": rec["timings"]["train_s"],
        "campaign_s": rec["timings"]["campaigns_s"],
        "campaign_sim_time_s": cond.get("sim_time_s"),
        "success_rate": cond["success_rate"],
        "trials": cond["trials"],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-real", action="store_true", help="only the optimiser overhead")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--condition", default="day")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--data", default="data/synth")
    ap.add_argument("--init-model", default="models/helipad.pt")
    ap.add_argument("--train-arg", action="append", default=[], help="extra train argument (repeatable)")
    ap.add_argument(
        "--campaign-arg", action="append", default=[], help="extra campaign argument (repeatable)"
    )
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args()
    os.chdir(ROOT)
    res = {"cpu_count": os.cpu_count(), **overhead(args.repeats)}
    res["real"] = {"skipped": "--no-real"} if args.no_real else real_iteration(args)
    per_iter = res["suggest_s_n35"] + 2 * res["journal_append_fsync_s"]
    res["overhead_per_iteration_s"] = per_iter
    if "iteration_wall_s" in res["real"]:
        res["overhead_over_job"] = per_iter / res["real"]["iteration_wall_s"]
    print(
        f"suggest (GP fit + UCB max): n=5 {res['suggest_s_n5'] * 1e3:.0f} ms, n=10 {res['suggest_s_n10'] * 1e3:.0f} ms, "
        f"n=20 {res['suggest_s_n20'] * 1e3:.0f} ms, n=35 {res['suggest_s_n35'] * 1e3:.0f} ms"
    )
    print(
        f"journal append+fsync {res['journal_append_fsync_s'] * 1e3:.2f} ms, rebuild of 35 {res['journal_rebuild_s_35'] * 1e3:.1f} ms"
    )
    real = res["real"]
    if "iteration_wall_s" in real:
        print(
            f"baseline = one real iteration: {real['iteration_wall_s']:.1f} s (train {real['train_s']:.1f} s, "
            f"campaign of {real['trials']} {real['campaign_s']:.1f} s); overhead/job = {res['overhead_over_job']:.2e}"
        )
    else:
        print(f"real iteration skipped: {real['skipped']}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
