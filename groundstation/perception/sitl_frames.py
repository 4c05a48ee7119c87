"""Detector evaluation on frames rendered by the SITL camera, per condition and altitude band.

Poses follow the campaign's start distribution (DESIGN.md): uniform within +-40 m of the pad
horizontally, heights in bands up to 120 m, level attitude with a random heading, and no motion
(so no motion blur: this measures the domain gap, not the flight). A frame counts toward recall when
the true pad box is in view; it is found when a detection at or above the detector's threshold has
IoU >= 0.5 with it. Mean confidence is the best matching detection's score, 0 where missed.
The ``sitl.camera`` import is deferred: the ground station uses the renderer as a library here
only to score perception offline; flights still go through the processes and links.
"""

from __future__ import annotations

import logging

import numpy as np

from companion.perception.boxes import box_iou_np

log = logging.getLogger(__name__)

ALTITUDE_BANDS_M = ((5.0, 20.0), (20.0, 60.0), (60.0, 120.0))
HORIZONTAL_RANGE_M = 40.0
MATCH_IOU = 0.5


def sample_poses(n: int, band_m: tuple[float, float], seed: int) -> list[tuple[np.ndarray, float]]:
    """n (pos_ned_m, yaw_rad) poses above the pad at local (0, 0, 0)."""
    rng = np.random.default_rng([seed, int(band_m[0] * 10), int(band_m[1] * 10), 0x5F])
    out = []
    for _ in range(n):
        ne = rng.uniform(-HORIZONTAL_RANGE_M, HORIZONTAL_RANGE_M, 2)
        out.append((np.array([ne[0], ne[1], -rng.uniform(*band_m)]), float(rng.uniform(-np.pi, np.pi))))
    return out


def evaluate_on_sitl_frames(detector, conditions: list[str], frames_per_band: int, seed: int = 0,
                            bands_m: tuple[tuple[float, float], ...] = ALTITUDE_BANDS_M) -> dict:
    """{condition: {band: {frames_in_view, recall, mean_confidence}}, plus an 'all' band per condition."""
    from sitl.camera import Camera, euler_to_quat  # deferred: see the module docstring

    cam = Camera.from_config(condition=conditions[0], seed=seed)
    results: dict[str, dict] = {}
    for cond in conditions:
        cam.set_condition(cond, seed)
        per_band, all_hits, all_conf = {}, [], []
        for band in bands_m:
            hits, confs = [], []
            for k, (pos, yaw) in enumerate(sample_poses(frames_per_band, band, seed)):
                frame = cam.render(pos, euler_to_quat(0.0, 0.0, yaw), np.zeros(3), np.zeros(3), 0.1 * k)
                if frame.pad_box_px is None:
                    continue
                dets = detector.detect(frame.image_bgr)
                ious = [box_iou_np(np.array(d.box_xyxy_px), np.array(frame.pad_box_px))[0, 0] for d in dets]
                good = [d.confidence for d, iou in zip(dets, ious, strict=True) if iou >= MATCH_IOU]
                hits.append(bool(good))
                confs.append(max(good) if good else 0.0)
            per_band[f"{band[0]:.0f}-{band[1]:.0f}m"] = _summary(hits, confs)
            all_hits += hits
            all_conf += confs
        per_band["all"] = _summary(all_hits, all_conf)
        results[cond] = per_band
        log.info("SITL frames %s: recall %.2f, mean confidence %.2f", cond, per_band["all"]["recall"],
                 per_band["all"]["mean_confidence"])
    return results


def _summary(hits: list[bool], confs: list[float]) -> dict:
    n = len(hits)
    return {"frames_in_view": n, "recall": float(np.mean(hits)) if n else float("nan"),
            "mean_confidence": float(np.mean(confs)) if n else float("nan")}
