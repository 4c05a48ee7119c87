"""Vehicle model speed: single-vehicle steps per wall second (lax.scan chunks, as the SITL steps it) and
batched vehicle-steps per second for 1, 100, 1000 and 10000 vehicles.

The batched figures use ``VehicleSim.advance_batch`` (the same step functions on a batch-last layout) in
this process's default JAX set-up, one CPU device; ``jax.vmap`` of the single-vehicle ``advance`` is
measured beside it for 1000 vehicles, and so is ``advance_batch`` over every core (a child process with
``XLA_FLAGS=--xla_force_host_platform_device_count=<cores>``, the batch split across them).
Baseline named in the output: real time at 200 Hz (200 steps/s) for the single figure, the single
figure itself for the batched ones. Targets: single >= 10,000 steps/s, 1000 batched >= 1e6 vehicle-steps/s.

    .venv/bin/python benchmarks/vehicle.py [--json FILE] [--quick]
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from sitl.vehicle import Reference, VehicleSim, advance  # noqa: E402

SINGLE_TARGET = 10_000.0
BATCH_TARGET = 1_000_000.0
BATCH_STEPS = {1: 2000, 100: 400, 1000: 100, 10000: 20}


def _timed(fn, *args, repeats: int) -> float:
    """Best wall time of ``repeats`` runs after one warm-up (compile) run."""
    jax.block_until_ready(fn(*args))
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def bench_single(sim: VehicleSim, chunk: int, n_chunks: int) -> float:
    state = sim.hover_state([0.0, 0.0, -50.0], 0.0)
    ref = Reference.velocity([1.0, 0.5, 0.2], yaw=0.3)

    def run(s):
        for _ in range(n_chunks):
            s = sim.advance(s, ref, chunk)
        return s

    return chunk * n_chunks / _timed(run, state, repeats=3)


def batch_inputs(sim: VehicleSim, n: int):
    """``n`` hovering vehicles at different heights, each told a different velocity (leading batch axis)."""
    rng = np.random.default_rng(0)
    one = sim.hover_state([0.0, 0.0, -50.0], 0.0)
    stacked = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (n, *a.shape)), one)
    down = jnp.asarray(rng.uniform(-120, -20, n), dtype=jnp.float32)
    stacked = stacked._replace(
        vehicle=stacked.vehicle._replace(pos_ned_m=stacked.vehicle.pos_ned_m.at[:, 2].set(down))
    )
    vel = jnp.asarray(rng.uniform(-1, 1, (n, 3)), dtype=jnp.float32)
    refs = jax.vmap(lambda v: Reference.velocity(v, yaw=0.0))(vel)
    return stacked, refs


def bench_batched(sim: VehicleSim, n: int, steps: int, repeats: int = 3) -> float:
    states, refs = batch_inputs(sim, n)
    return n * steps / _timed(lambda s, r: sim.advance_batch(s, r, steps), states, refs, repeats=repeats)


def bench_vmap(sim: VehicleSim, n: int, steps: int) -> float:
    states, refs = batch_inputs(sim, n)
    run = jax.jit(jax.vmap(lambda s, r: advance(sim.model, s, r, steps)))
    return n * steps / _timed(run, states, refs, repeats=3)


def bench_all_cores(steps: int) -> dict | None:
    """``advance_batch`` of 1000 vehicles with one JAX CPU device per core, in a child process."""
    cores = os.cpu_count() or 1
    env = dict(
        os.environ,
        XLA_FLAGS=f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={cores}",
    )
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); import jax; from benchmarks.vehicle import bench_batched;"
        "from sitl.vehicle import VehicleSim;"
        "print(json.dumps({'devices': len(jax.devices()), 'rate': bench_batched(VehicleSim(), 1000, int(sys.argv[2]), 5)}))"
    )
    root = str(Path(__file__).resolve().parents[1])
    out = subprocess.run(
        [sys.executable, "-c", code, root, str(steps)], env=env, capture_output=True, text=True
    )
    if out.returncode != 0:
        print(f"all-cores run failed: {out.stderr.strip().splitlines()[-1:]}")
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--quick", action="store_true", help="fewer steps (smoke run)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    sim = VehicleSim()
    cpu0, wall0 = time.process_time(), time.perf_counter()
    scale = 0.2 if args.quick else 1.0
    single = bench_single(sim, chunk=200, n_chunks=max(1, int(25 * scale)))
    batched = {}
    for n in BATCH_STEPS:
        steps = max(10, int(scale * BATCH_STEPS[n]))
        batched[n] = bench_batched(sim, n, steps)
        print(
            f"batched {n:>6} vehicles: {batched[n]:>12,.0f} vehicle-steps/s  ({batched[n] / single:.1f}x single)"
        )
    steps_1000 = max(10, int(scale * BATCH_STEPS[1000]))
    vmapped = bench_vmap(sim, 1000, steps_1000)
    print(f"jax.vmap of advance, 1000 vehicles: {vmapped:>12,.0f} vehicle-steps/s")
    batched_rk2 = bench_batched(VehicleSim(overrides={"integrator": "rk2"}), 1000, steps_1000)
    print(f"batched   1000 vehicles, rk2: {batched_rk2:>12,.0f} vehicle-steps/s")
    cpu_share = (time.process_time() - cpu0) / (time.perf_counter() - wall0)
    all_cores = bench_all_cores(steps_1000)
    if all_cores:
        print(
            f"batched   1000 vehicles on {all_cores['devices']} CPU devices: {all_cores['rate']:>12,.0f} vehicle-steps/s"
        )
    print(
        f"single vehicle: {single:,.0f} steps/s ({single / 200:.0f}x real time at 200 Hz; target {SINGLE_TARGET:,.0f})"
    )
    print(f"batched 1000: {batched[1000]:,.0f} vehicle-steps/s (target {BATCH_TARGET:,.0f})")
    print(
        f"this process got {cpu_share:.2f} CPU-seconds per wall second (machine load: {os.getloadavg()[0]:.1f})"
    )
    report = {
        "single_steps_per_s": single,
        "batched_vehicle_steps_per_s": batched[1000],
        "batched_by_n": {str(k): v for k, v in batched.items()},
        "vmap_vehicle_steps_per_s": vmapped,
        "batched_vehicle_steps_per_s_rk2": batched_rk2,
        "batched_vehicle_steps_per_s_all_cores": all_cores["rate"] if all_cores else None,
        "all_cores_devices": all_cores["devices"] if all_cores else None,
        "realtime_factor_single": single / 200.0,
        "dtype": "float32",
        "integrator": sim.config.integrator.value,
        "cpu_seconds_per_wall_second": cpu_share,
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        "single_target_met": single >= SINGLE_TARGET,
        "batched_target_met": batched[1000] >= BATCH_TARGET,
    }
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
