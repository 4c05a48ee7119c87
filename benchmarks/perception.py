"""Perception benchmark: inference latency, training throughput, accuracy on synthetic val and SITL frames.

    .venv/bin/python benchmarks/perception.py [--model models/helipad.pt] [--json FILE]

Baselines measured in the same run: latency with 2 threads against 1 thread (and the 15 ms target,
a fraction of the 100 ms camera period); training throughput at the shipped config. Accuracy: the
shipped model on the held-out val split of make-model's satellite tiles (regenerated if absent, seeded),
and recall / mean confidence on frames of the SITL camera per condition (a different world: the
domain gap the BO service is meant to close).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from pathlib import Path

# run as a script, this folder would come first on sys.path and its companion.py would shadow the package
sys.path[0] = str(Path(__file__).resolve().parents[1])

import numpy as np  # noqa: E402
import torch  # noqa: E402

from companion.control.geometry import Intrinsics, euler_to_quat  # noqa: E402
from companion.perception import Detector, HelipadNet, load_detector  # noqa: E402
from companion.perception.integrate import DarkFrameIntegrator, Shot  # noqa: E402
from companion.perception.model import cell_centres, flatten_outputs  # noqa: E402
from companion.perception.tiled import TiledDetector  # noqa: E402
from groundstation.dataset.synth import generate_tile  # noqa: E402
from groundstation.perception.augment import augment, sample_rng  # noqa: E402
from groundstation.perception.data import load_split  # noqa: E402
from groundstation.perception.loss import assign_targets, detection_loss  # noqa: E402
from groundstation.perception.make_model import DEFAULT_N_TILES, REPO, ensure_synth  # noqa: E402
from groundstation.perception.sitl_frames import evaluate_on_sitl_frames  # noqa: E402
from groundstation.perception.train import evaluate_split, load_train_config  # noqa: E402

LATENCY_TARGET_MS = 15.0
CONDITIONS = ["day", "dusk", "night", "rain", "night_rain", "fog"]


class FocusedSearch:
    """The search step around a tracked target (``detector.search_focus``): whole frame + one crop."""

    def __init__(self, tiled: TiledDetector, box: tuple[float, float, float, float]) -> None:
        self.tiled, self.box = tiled, box

    def detect(self, img):
        return self.tiled.detect(img, self.box)


def latency_ms(det, threads: int, n: int = 60) -> tuple[float, float, float]:
    """Wall p50, p99 and the mean process CPU time per call (all ms); CPU time is what load cannot inflate."""
    torch.set_num_threads(threads)
    img = generate_tile(123, 0)[0][96:544, 96:544].copy()  # a 448 x 448 frame
    for _ in range(5):
        det.detect(img)
    ts = []
    cpu0 = time.process_time()
    for _ in range(n):
        t0 = time.perf_counter()
        det.detect(img)
        ts.append((time.perf_counter() - t0) * 1e3)
    cpu_ms = (time.process_time() - cpu0) * 1e3 / n
    return float(np.percentile(ts, 50)), float(np.percentile(ts, 99)), cpu_ms


def integration_ms(frames: int = 5, n: int = 60) -> tuple[float, float]:
    """Wall p50 and mean thread CPU (ms) of the dark-frame integration of a 448 x 448 frame: 4 ground-plane
    warps, the median of 5 and the stretch, with the vehicle drifting, turning and sinking a little."""
    rng = np.random.default_rng(0)
    k = Intrinsics(224.0, 224.0, 224.0, 224.0, 448, 448)
    integ = DarkFrameIntegrator(frames, dark_below=0.25, max_shift_px=1e9)
    imgs = [rng.integers(0, 60, (448, 448, 3), dtype=np.uint8) for _ in range(8)]
    ts, cpu = [], 0.0
    for i in range(n + frames):
        shot = Shot(imgs[i % 8], np.array([0.05 * i, 0.0, -60.0 + 0.02 * i]), euler_to_quat(0.0, 0.01, 0.002 * i),
                    60.0 - 0.02 * i)  # fmt: skip
        t0, c0 = time.perf_counter(), time.thread_time()
        _, integrated = integ.push(shot, k)
        if i >= frames:
            assert integrated
            ts.append(time.perf_counter() - t0)
            cpu += time.thread_time() - c0
    return 1e3 * float(np.percentile(ts, 50)), 1e3 * cpu / n


def train_images_per_s(cfg, data, steps: int = 6) -> float:
    tcfg = load_train_config()
    torch.set_num_threads(tcfg.num_threads)
    torch.manual_seed(0)
    model = HelipadNet(cfg).train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
    c_t, s_t = cell_centres(cfg.input_size_px)
    c, s = c_t.numpy(), s_t.numpy()
    n, t0 = 0, 0.0
    for step in range(steps + 1):
        if step == 1:
            t0 = time.perf_counter()  # the first step pays one-off allocation
        idx = range(step * tcfg.batch_size, (step + 1) * tcfg.batch_size)
        imgs, poss, tgts = [], [], []
        for i in idx:
            img, boxes = augment(
                data.images[i % len(data)], data.boxes[i % len(data)], 0.5, 0.4, sample_rng(0, 0, i)
            )
            p, t = assign_targets(boxes, c, s)
            imgs.append(img[..., ::-1])
            poss.append(p)
            tgts.append(t)
        x = torch.from_numpy(np.ascontiguousarray(np.stack(imgs))).permute(0, 3, 1, 2).float() / 255.0
        loss, _ = detection_loss(
            flatten_outputs(model(x)),
            torch.from_numpy(np.stack(poss)),
            torch.from_numpy(np.stack(tgts)),
            c_t,
            s_t,
        )
        opt.zero_grad()
        loss.backward()
        opt.step()
        n += len(idx) if step else 0
    return n / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=str(REPO / "models" / "helipad.pt"))
    ap.add_argument("--data", default=str(REPO / "out" / "make-model" / f"synth_n{DEFAULT_N_TILES}_s0"))
    ap.add_argument(
        "--sitl-frames-per-band",
        type=int,
        default=4,
        help="SITL frames per altitude band and condition (0: skip)",
    )
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    det = load_detector(args.model)
    load_1min = os.getloadavg()[0]
    p50_1, p99_1, cpu_1 = latency_ms(det, 1)
    p50, p99, cpu_2 = latency_ms(det, 2)
    search_p50, search_p99, search_cpu = (
        latency_ms(TiledDetector(det, 2), 2) if isinstance(det, Detector) else (0, 0, 0)
    )
    focus_p50, focus_p99, focus_cpu = (
        latency_ms(FocusedSearch(TiledDetector(det, 2), (200.0, 200.0, 232.0, 232.0)), 2)
        if isinstance(det, Detector)
        else (0, 0, 0)
    )
    integ_p50, integ_cpu = integration_ms()
    ensure_synth(Path(args.data), DEFAULT_N_TILES, 0)
    tcfg = load_train_config()
    val = load_split(args.data, "val", det.cfg.input_size_px)
    acc = evaluate_split(det, val, tcfg.eval_conf_threshold, tcfg.pr_conf_threshold)
    ips = train_images_per_s(det.cfg, val)
    torch.set_num_threads(det.cfg.num_threads)
    sitl = {}
    if args.sitl_frames_per_band > 0:
        sitl = evaluate_on_sitl_frames(det, CONDITIONS, args.sitl_frames_per_band, seed=0)
    out = {
        "model": args.model,
        "input_size_px": det.cfg.input_size_px,
        "latency_ms_p50_2threads": p50,
        "latency_ms_p99_2threads": p99,
        "latency_ms_p50_1thread_baseline": p50_1,
        "latency_ms_p99_1thread_baseline": p99_1,
        "speedup_2_vs_1_thread": p50_1 / p50,
        "cpu_ms_per_frame_1thread": cpu_1,
        "cpu_ms_per_frame_2threads": cpu_2,
        "load_average_1min_at_start": load_1min,
        "cpu_count": os.cpu_count(),
        "latency_target_ms": LATENCY_TARGET_MS,
        "p50_over_target": p50 / LATENCY_TARGET_MS,
        "train_images_per_s_1thread": ips,
        "search_2x2_latency_ms_p50_2threads": search_p50,
        "search_2x2_latency_ms_p99_2threads": search_p99,
        "search_2x2_cpu_ms_per_frame_2threads": search_cpu,
        "search_2x2_over_tracking_p50": search_p50 / p50,
        "search_focus_latency_ms_p50_2threads": focus_p50,
        "search_focus_latency_ms_p99_2threads": focus_p99,
        "search_focus_cpu_ms_per_frame_2threads": focus_cpu,
        "integrate_5_latency_ms_p50": integ_p50,
        "integrate_5_cpu_ms_per_frame": integ_cpu,
        "synthetic_val": {**acc, "n_images": len(val)},
        "sitl_frames": sitl,
    }
    print(
        f"latency p50 {p50:.1f} ms / p99 {p99:.1f} ms (2 threads); 1-thread baseline p50 {p50_1:.1f} ms "
        f"-> x{p50_1 / p50:.2f}; target {LATENCY_TARGET_MS:.0f} ms -> {p50 / LATENCY_TARGET_MS:.2f} of it"
    )
    print(
        f"CPU time per frame: {cpu_1:.1f} ms (1 thread), {cpu_2:.1f} ms (2 threads, summed); "
        f"load average {load_1min:.1f} on {os.cpu_count()} cores when started"
    )
    print(
        f"search step (whole frame + 2x2 crops, one batch of 5): p50 {search_p50:.1f} ms / p99 {search_p99:.1f} ms "
        f"(2 threads) = x{search_p50 / p50:.2f} the tracking detector; {1000 / max(search_p50, 1e-9):.0f} frames/s"
    )
    print(
        f"dark-frame integration (4 ground-plane warps, median of 5, stretch; before the detector, dark "
        f"frames only): p50 {integ_p50:.1f} ms, {integ_cpu:.1f} ms CPU a frame"
    )
    print(
        f"search around a tracked target (whole frame + 1 crop, detector.search_focus): p50 {focus_p50:.1f} ms, "
        f"CPU {focus_cpu:.1f} ms per frame against {search_cpu:.1f} ms for the 2x2 search"
    )
    print(f"training {ips:.1f} images/s (1 thread, input {det.cfg.input_size_px} px)")
    print(
        f"synthetic val ({len(val)} images): mAP50 {acc['map50']:.3f}  mAP50-95 {acc['map50_95']:.3f}  "
        f"P {acc['precision']:.3f}  R {acc['recall']:.3f}"
    )
    for cond, bands in sitl.items():
        cells = "  ".join(
            f"{b}: R {v['recall']:.2f} conf {v['mean_confidence']:.2f} (n={v['frames_in_view']})"
            for b, v in bands.items()
            if b != "probe"
        )
        print(f"SITL {cond:<10} {cells}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
