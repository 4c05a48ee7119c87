"""Recording benchmark: CPU per camera frame and per truth sample of ``groundstation.recording``, and bytes.

    .venv/bin/python benchmarks/recording.py [--frames 300] [--json FILE]

No processes or Zenoh: the converters and the Foxglove MCAP sink, fed the messages a 10 Hz camera and
20 Hz truth produce. Frames are real 448x448 SITL renders (day, a descent from 60 to 10 m over the pad). The named
baseline, measured in the same run, is a JPEG frame logged as it arrives (what realtime runs send);
``raw_vs_baseline`` is the cost of a raw bgr8 frame (lockstep campaigns), JPEG-encoded by the recorder.
CPU time is thread time, so the figure is what one core gives when other work shares the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import cv2  # noqa: E402
import foxglove  # noqa: E402
import numpy as np  # noqa: E402
from foxglove import channels as fc  # noqa: E402

from groundstation.recording import convert  # noqa: E402
from msgs import CameraHeader, FrameDetections, SimTruth  # noqa: E402
from sitl.camera import Camera, Condition  # noqa: E402


def sitl_frames(n: int) -> list:
    """Day frames of a descent from 60 to 10 m over the pad, rendered by the SITL's camera."""
    cam = Camera.from_config(condition=Condition.DAY, seed=0)
    count = min(n, 30)
    frames = []
    for i in range(count):
        d = -60.0 + 50.0 * i / max(1, count - 1)
        f = cam.render(np.array([3.0, -2.0, d]), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3), 0.1 * i)
        frames.append(f.image_bgr)
    return [frames[i % count] for i in range(n)]


def per_item_cpu_ms(items: list, log_one) -> float:
    t0 = time.thread_time()
    for i, item in enumerate(items):
        log_one(i, item)
    return (time.thread_time() - t0) / len(items) * 1e3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    images = sitl_frames(args.frames)
    h, w = images[0].shape[:2]
    jpegs = [cv2.imencode(".jpg", im, [cv2.IMWRITE_JPEG_QUALITY, 90])[1].tobytes() for im in images]
    raws = [im.tobytes() for im in images]
    hdr = {"width": w, "height": h, "fx": w / 2, "fy": h / 2, "cx": w / 2, "cy": h / 2}
    det = FrameDetections(seq=0, stamp_us=0, boxes_px=((100.0, 120.0, 220.0, 240.0),), confidences=(0.8,),
                          track_id=1, track_box_px=(100.0, 120.0, 220.0, 240.0))  # fmt: skip
    truth = SimTruth(t_s=1.0, pos_ned_m=(1.0, 2.0, -30.0), vel_ned_m_s=(0.1, 0.0, 1.0), quat_wxyz=(1.0, 0, 0, 0),
                     landed=False, armed=True, mode="offboard", pad_ned_m=(0.0, 0.0, 0.0))  # fmt: skip
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, payloads, enc in (("jpeg_frame", jpegs, "jpeg"), ("raw_frame", raws, "bgr8")):
            ctx = foxglove.Context()
            path = Path(tmp) / f"{name}.mcap"
            writer = foxglove.open_mcap(str(path), context=ctx)
            img_ch = fc.CompressedImageChannel("/camera/image", context=ctx)
            ann_ch = fc.ImageAnnotationsChannel("/camera/detections", context=ctx)

            def log_frame(i, payload, enc=enc, img_ch=img_ch, ann_ch=ann_ch):
                us = i * 100_000
                header = CameraHeader(seq=i, stamp_us=us, encoding=enc, **hdr)
                img_ch.log(convert.image(header, payload), log_time=us * 1000)
                ann_ch.log(convert.detections(det), log_time=us * 1000)

            results[f"{name}_cpu_ms"] = per_item_cpu_ms(payloads, log_frame)
            writer.close()
            results[f"{name}_kB"] = path.stat().st_size / len(payloads) / 1e3
        ctx = foxglove.Context()
        writer = foxglove.open_mcap(str(Path(tmp) / "truth.mcap"), context=ctx)
        tf_ch = fc.FrameTransformsChannel("/tf", context=ctx)
        results["truth_sample_cpu_ms"] = per_item_cpu_ms(
            range(args.frames * 2), lambda i, _: tf_ch.log(convert.transforms(truth), log_time=i * 50_000_000)
        )
        writer.close()
    results["raw_vs_baseline"] = results["raw_frame_cpu_ms"] / results["jpeg_frame_cpu_ms"]
    # one second of sim time: 10 frames (+ their boxes) and 20 truth samples
    results["lockstep_cpu_ms_per_sim_s"] = (
        10 * results["raw_frame_cpu_ms"] + 20 * results["truth_sample_cpu_ms"]
    )
    results["frames"], results["size_px"] = args.frames, [w, h]
    for k, v in results.items():
        print(f"{k:<28} {v:.3f}" if isinstance(v, float) else f"{k:<28} {v}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
