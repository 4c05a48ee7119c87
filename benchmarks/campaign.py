"""Campaign throughput and the per-frame CPU budget, for 1-4 workers, by day and by night.

Runs ``python -m groundstation campaign`` (what a user and the BO service run) for each condition and
worker count, and while it runs reads every thread's CPU time of the whole process tree from ``/proc``
every 0.2 s (threads carry kernel names: ``msgs/profiling.py``). Each process also reports the thread
CPU of the stages one thread does in turn (``stages_cpu`` in the pair's stats JSON). Together they give
the CPU per camera frame of each stage: render, encode, transport, decode, detector, tracking and
control, MAVSDK/MAVLink both ways, physics, autopilot ticks, ground station, and start-up apart. The
implied limit on this machine is ``cores x 0.1 s / CPU per frame`` (a frame is 0.1 s of sim time), in
x real time; the campaign's own speedup (wall time including start-up) is shown against it.

    .venv/bin/python benchmarks/campaign.py [--trials 10] [--conditions day,night] [--workers 1,2,3,4]
        [--seed 0] [--json FILE] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from msgs.profiling import process_tree

ROOT = Path(__file__).resolve().parents[1]
FRAME_SIM_S = 0.1  # the camera's 10 Hz
WALL_KEYS = ("wall_time_s", "worker")
ZENOH_THREADS = re.compile(r"^(rx|tx|net|acc|app)-\d+$")
TCK = os.sysconf("SC_CLK_TCK")

# stage -> how it is measured (for the docs table)
STAGES = {
    "render": "renderer child: Camera.render (warp, exposure, weather, noise)",
    "encode": "renderer child: Camera.encode (JPEG, or none for raw bgr8)",
    "transport": "renderer -> SITL pipe, SITL relay, Zenoh threads of every process",
    "decode": "companion vision thread: payload -> BGR",
    "detector": "companion vision thread: preprocess, network, NMS",
    "tracking_control": "companion loop: SORT, target selection, mission, PID, FrameAck",
    "mavsdk_mavlink": "companion loop rest (asyncio, MAVSDK callbacks, setpoints), MAVSDK threads, SITL MAVLink rx, heartbeats and telemetry",
    "physics": "SITL loop: advance_observe (JAX) and XLA threads",
    "autopilot": "SITL loop: autopilot, truth, frame hand-off, sim control, loop rest",
    "ground_station": "ground station: trial loops, truth monitor, .tlog recorder, Zenoh (its main thread's imports, reports and plots count as start-up)",
}


class TreeSampler(threading.Thread):
    """Cumulative CPU seconds of every thread of a process tree, keyed (pid, tid) -> (role, name, s)."""

    def __init__(self, root_pid: int) -> None:
        super().__init__(daemon=True)
        self.root, self.cpu, self.roles = root_pid, {}, {}
        self.done = threading.Event()

    def run(self) -> None:
        while not self.done.is_set():
            for pid in process_tree(self.root):
                # read every time: a child caught between fork and exec still shows its parent's command line
                role = self.roles[pid] = _role(pid)
                try:
                    tids = os.listdir(f"/proc/{pid}/task")
                except OSError:
                    continue
                for tid in tids:
                    try:
                        st = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
                    except OSError:
                        continue
                    name = st[st.index("(") + 1 : st.rindex(")")]
                    f = st.rsplit(")", 1)[1].split()
                    self.cpu[(pid, int(tid))] = (role, name, (int(f[11]) + int(f[12])) / TCK)
            time.sleep(0.2)

    def by_thread(self) -> dict[tuple[str, str], float]:
        out: dict[tuple[str, str], float] = defaultdict(float)
        for role, name, s in self.cpu.values():
            out[(role, ZENOH_THREADS.sub("zenoh", name) if ZENOH_THREADS.match(name) else name)] += s
        return dict(out)


def _role(pid: int) -> str:
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_text()
    except OSError:
        return "other"
    for key, role in (("groundstation", "groundstation"), ("multiprocessing.spawn", "renderer"),
                      ("-m\0companion", "companion"), ("-m\0sitl", "sitl")):  # fmt: skip
        if key in cmd:
            return role
    return "other"


def _stage(stats: list[dict], *path: str) -> float:
    """Sum of one stage's cpu_s over the pairs' stats files."""
    total = 0.0
    for s in stats:
        node = s.get("stages_cpu", {})
        for key in path:
            node = node.get(key, {}) if isinstance(node, dict) else {}
        total += float(node.get("cpu_s", 0.0)) if isinstance(node, dict) else 0.0
    return total


def budget(threads: dict[tuple[str, str], float], sitl: list[dict], comp: list[dict]) -> dict[str, float]:
    """CPU seconds per stage (steady state) and start-up, from thread totals and in-process stages."""
    t = defaultdict(float, threads)
    role_total = defaultdict(float)
    for (role, _), s in threads.items():
        role_total[role] += s
    startup = {
        "sitl": sum(float(s.get("startup_cpu_s") or 0.0) for s in sitl),
        "renderer": _stage(sitl, "renderer", "startup"),
        "companion": sum(float(s.get("startup_cpu_s") or 0.0) for s in comp),
    }
    render, encode, send = (_stage(sitl, "renderer", k) for k in ("render", "encode", "send"))
    relay = t[("sitl", "sitl-cam-relay")]
    zen = sum(s for (role, name), s in threads.items() if name == "zenoh")
    decode, detect = _stage(comp, "camera", "decode"), _stage(comp, "loop", "detect")
    track = sum(_stage(comp, "loop", k) for k in ("track", "control", "ack"))
    physics = _stage(sitl, "sim_loop", "physics") + sum(
        s for (r, n), s in threads.items() if r == "sitl" and n.startswith("tf_")
    )
    loop_stages = {
        k: _stage(sitl, "sim_loop", k)
        for k in ("autopilot", "telemetry", "truth", "frame", "sim_control", "physics")
    }
    sitl_loop_rest = max(0.0, t[("sitl", "sitl-loop")] - sum(loop_stages.values()) - startup["sitl"])
    comp_loop_rest = max(0.0, t[("companion", "comp-loop")] - track - startup["companion"])
    vision_rest = max(0.0, t[("companion", "comp-vision")] - decode - detect)
    mav = (comp_loop_rest + t[("companion", "mavsdk")] + t[("sitl", "sitl-mav-rx")] + t[("sitl", "sitl-mav-hb")]
           + loop_stages["telemetry"])  # fmt: skip
    out = {
        "render": render, "encode": encode, "transport": send + relay + zen, "decode": decode,
        "detector": detect + vision_rest, "tracking_control": track, "mavsdk_mavlink": mav, "physics": physics,
        "autopilot": loop_stages["autopilot"] + loop_stages["truth"] + loop_stages["frame"]
        + loop_stages["sim_control"] + sitl_loop_rest,
        # its main thread imports, pins the model, writes reports and draws the plots: fixed per campaign
        "ground_station": role_total["groundstation"] - t[("groundstation", "gs-main")],
    }  # fmt: skip
    startup["groundstation"] = t[("groundstation", "gs-main")]
    accounted = sum(out.values()) + sum(startup.values())
    out["other"] = max(0.0, sum(threads.values()) - accounted)
    return {**out, **{f"startup_{k}": v for k, v in startup.items()}}


def run_one(condition: str, workers: int, args: argparse.Namespace, out: Path) -> dict:
    d = out / f"{condition}_w{workers}"
    if d.exists():
        shutil.rmtree(d)
    report = d / "report.json"
    cmd = [sys.executable, "-m", "groundstation", "campaign", "--trials", str(args.trials), "--condition",
           condition, "--seed", str(args.seed), "--model", args.model, "--workers", str(workers),
           "--out", str(d), "--report", str(report), "--no-progress"]  # fmt: skip
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sampler = TreeSampler(proc.pid)
    sampler.start()
    _, err = proc.communicate(timeout=args.timeout_s)
    sampler.done.set()
    sampler.join()
    wall = time.monotonic() - t0
    if proc.returncode != 0:
        sys.exit(f"campaign {condition} with {workers} worker(s) failed ({proc.returncode}):\n{err[-3000:]}")
    rep = json.loads(report.read_text())
    sitl = [json.loads(p.read_text()) for p in sorted((d / "logs").glob("worker*_sitl_stats.json"))]
    comp = [json.loads(p.read_text()) for p in sorted((d / "logs").glob("worker*_companion*_stats.json"))]
    frames = sum(int(s.get("frames", {}).get("published", 0)) for s in sitl)
    threads = sampler.by_thread()
    b = budget(threads, sitl, comp)
    steady = sum(v for k, v in b.items() if not k.startswith("startup_"))
    startup = sum(v for k, v in b.items() if k.startswith("startup_"))
    cores = len(os.sched_getaffinity(0))
    per_frame_ms = {k: 1e3 * v / max(frames, 1) for k, v in b.items()}
    cpu_frame_ms = 1e3 * steady / max(frames, 1)
    limit_x = cores * FRAME_SIM_S * 1e3 / cpu_frame_ms if cpu_frame_ms > 0 else 0.0
    return {
        "condition": condition, "workers": workers, "trials": args.trials, "frames": frames,
        "sim_time_s": rep["sim_time_s"], "wall_time_s": rep["wall_time_s"], "process_wall_s": wall,
        "speedup": rep["speedup"], "success_rate": rep["success_rate"],
        "startup_wall_s_per_worker": [s["wall_s"] for s in rep.get("startups", [])],
        "cpu_total_s": sum(threads.values()), "cpu_startup_s": startup,
        "cpu_per_frame_ms": cpu_frame_ms, "stage_ms_per_frame": per_frame_ms,
        "limit_x": limit_x, "fraction_of_limit": rep["speedup"] / limit_x if limit_x else 0.0,
        "idle_core_ms_per_frame": max(0.0, 1e3 * (wall * cores - sum(threads.values())) / max(frames, 1)),
        "threads_cpu_s": {f"{r}/{n}": round(s, 3) for (r, n), s in sorted(threads.items(), key=lambda x: -x[1]) if s >= 0.01},
        "rows": [{k: v for k, v in r.items() if k not in WALL_KEYS} for r in rep["trials"]],
    }  # fmt: skip


def print_table(results: list[dict]) -> None:
    from rich.console import Console
    from rich.table import Table

    tab = Table(title="CPU per camera frame (ms) and throughput")
    tab.add_column("stage")
    for r in results:
        tab.add_column(f"{r['condition']} w{r['workers']}", justify="right")
    for stage in [*STAGES, "other"]:
        tab.add_row(stage, *[f"{r['stage_ms_per_frame'][stage]:.2f}" for r in results])
    tab.add_row("[bold]sum (steady)", *[f"[bold]{r['cpu_per_frame_ms']:.2f}" for r in results])
    tab.add_row("start-up CPU s (all pairs)", *[f"{r['cpu_startup_s']:.1f}" for r in results])
    tab.add_row("idle core-ms per frame", *[f"{r['idle_core_ms_per_frame']:.2f}" for r in results])
    tab.add_row("[bold]limit (x real time)", *[f"[bold]{r['limit_x']:.1f}" for r in results])
    tab.add_row("[bold]reached (x real time)", *[f"[bold]{r['speedup']:.1f}" for r in results])
    tab.add_row("fraction of limit", *[f"{r['fraction_of_limit']:.0%}" for r in results])
    tab.add_row("success", *[f"{r['success_rate']:.0%}" for r in results])
    Console().print(tab)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--conditions", default="day,night")
    ap.add_argument("--workers", default="1,2,3,4", help="worker counts to measure, comma-separated")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--model", default="models/helipad.pt")
    ap.add_argument("--timeout-s", type=float, default=3600.0)
    ap.add_argument("--out", help="keep the campaign folders here (default: a temporary folder)")
    ap.add_argument("--json", "--report", dest="json", help="write the figures here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as tmp:
        out = Path(args.out) if args.out else Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        pinned = (
            out / "model.pt"
        )  # every run flies the same bytes even if the shipped model is rebuilt meanwhile
        shutil.copyfile(ROOT / args.model, pinned)
        args.model = str(pinned)
        load0 = os.getloadavg()
        results = [
            run_one(c, int(w), args, out) for c in args.conditions.split(",") for w in args.workers.split(",")
        ]
    print_table(results)
    same = {c: len({json.dumps(r["rows"], sort_keys=True) for r in results if r["condition"] == c}) == 1
            for c in args.conditions.split(",")}  # fmt: skip
    print(f"same per-trial results across worker counts: {same}")
    res = {
        "trials": args.trials, "seed": args.seed, "cores": len(os.sched_getaffinity(0)),
        "load_average_before": load0, "load_average_after": os.getloadavg(),
        "date": time.strftime("%Y-%m-%d %H:%M"), "stages": STAGES, "same_trials_across_workers": same,
        "runs": [{k: v for k, v in r.items() if k != "rows"} for r in results],
        "targets": {"day_x": 12.0, "night_x": 10.0, "fraction_of_limit": 0.85},
    }  # fmt: skip
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
