"""A long campaign keeps memory flat and its report current: N short trials, RSS sampled throughout.

Runs ``python -m groundstation campaign`` with N (default 500) one-second trials on one pair (camera
off, so each trial is a reset, a land command and a second of sim time: the machinery of a trial without
its cost), samples the resident memory of the ground station and of its children every 0.5 s, and reads
``report.json`` as it is rewritten after each trial. Prints the RSS after the first 10% of trials and at
the end, the growth per 100 trials (while trials fly; the plots of all N trajectories at the end are reported
apart), and whether ``trials_done`` only ever grew to N.

    .venv/bin/python benchmarks/campaign_memory.py [--trials 500] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from msgs.profiling import process_tree

ROOT = Path(__file__).resolve().parents[1]
PAGE = os.sysconf("SC_PAGE_SIZE")


def _rss_mb(pid: int) -> float:
    try:
        return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE / 2**20
    except (OSError, IndexError, ValueError):
        return 0.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=500)
    ap.add_argument("--json", "--report", dest="json", help="write the figures here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_memory_") as tmp:
        out = Path(tmp)
        report = out / "report.json"
        cmd = [sys.executable, "-m", "groundstation", "campaign", "--trials", str(args.trials), "--workers", "1",
               "--condition", "day", "--seed", "0", "--out", str(out), "--no-progress",
               "--set", "processes.no_camera=true", "--set", "trial.timeout_sim_s=1", "--set", "probe.enabled=false",
               "--set", "start.height_min_m=10", "--set", "start.height_max_m=12"]  # fmt: skip
        t0 = time.monotonic()
        errlog = (out / "stderr.log").open("w")  # a file, not a pipe: nobody reads a pipe until the end
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=errlog, text=True)
        samples: list[tuple[float, int, float, float]] = []  # wall, trials_done, GS MB, children MB
        done_seen: list[int] = []
        while proc.poll() is None:
            try:
                done = json.loads(report.read_text())["trials_done"]
            except (OSError, ValueError, KeyError):
                done = done_seen[-1] if done_seen else 0
            done_seen.append(done)
            kids = sum(_rss_mb(p) for p in process_tree(proc.pid)[1:])
            samples.append((time.monotonic() - t0, done, _rss_mb(proc.pid), kids))
            time.sleep(0.5)
        errlog.close()
        err = (out / "stderr.log").read_text()
        if proc.returncode != 0:
            sys.exit(f"campaign failed ({proc.returncode}): {err[-2000:]}")
        final = json.loads(report.read_text())
    n = args.trials
    flying = [s for s in samples if s[1] < n]  # after the last trial come the plots of all n trajectories
    early = [s for s in flying if s[1] >= max(1, n // 10)]
    late = [s for s in flying if s[1] >= n - max(1, n // 10)]
    gs0, gs1 = early[0][2], max(s[2] for s in late)
    ch0, ch1 = early[0][3], max(s[3] for s in late)
    span = max(1, late[-1][1] - early[0][1])
    half = [s for s in flying if s[1] >= n // 2]
    gs_half, ch_half = half[0][2], half[0][3]
    span2 = max(1, late[-1][1] - half[0][1])
    res = {
        "trials": n, "wall_s": samples[-1][0], "trials_done": final["trials_done"],
        "report_monotonic": all(b >= a for a, b in zip(done_seen, done_seen[1:], strict=False)),
        "gs_rss_mb_at_10pct": gs0, "gs_rss_mb_at_end": gs1, "gs_growth_mb_per_100_trials": 100 * (gs1 - gs0) / span,
        "children_rss_mb_at_10pct": ch0, "children_rss_mb_at_end": ch1,
        "children_growth_mb_per_100_trials": 100 * (ch1 - ch0) / span,
        "gs_rss_mb_peak_while_plotting": max(s[2] for s in samples),
        "gs_rss_mb_at_50pct": gs_half, "gs_growth_mb_per_100_trials_second_half": 100 * (gs1 - gs_half) / span2,
        "children_growth_mb_per_100_trials_second_half": 100 * (ch1 - ch_half) / span2,
        "rss_mb_series": [[round(s[0], 1), s[1], round(s[2], 1), round(s[3], 1)] for s in samples[:: max(1, len(samples) // 60)]],
        "load_average": os.getloadavg(), "date": time.strftime("%Y-%m-%d %H:%M"),
    }  # fmt: skip
    for k, v in res.items():
        if k == "rss_mb_series":
            continue
        print(f"{k:36s} {v:.2f}" if isinstance(v, float) else f"{k:36s} {v}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0 if res["trials_done"] == n and res["report_monotonic"] else 1


if __name__ == "__main__":
    sys.exit(main())
