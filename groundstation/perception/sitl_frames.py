"""Detector evaluation on frames rendered by the SITL camera, per condition and 20 m altitude band.

Poses follow the campaign's start distribution (DESIGN.md): uniform within +-40 m of the pad
horizontally, heights in 20 m bands up to 120 m, level attitude with a random heading, and no motion
(so no motion blur: this measures the domain gap, not the flight). The town's layout seed
(``world_seed``) can be changed to a held-out layout; the pad stays at home.

Per band: a frame counts toward recall when at least half of the touchdown square's projected box
lies in the image (``MIN_VISIBLE_FRACTION``); it is found when a detection at or above the detector's
threshold has IoU >= 0.5 with the true (clipped) box. Every other detection is a false detection,
except one matching a pad that is mostly out of view (neither credited nor charged). Precision is
TP / (TP + FP) over all frames of the band (1.0 with no detections); ``false_per_frame`` is FP over
all frames, ``false_on_pad_per_frame`` the part of it centred on the pad in view (boxes around
part of it, such as its marking, and duplicates: a box-extent miss, not another object) and
``false_on_distractor_per_frame`` the part centred on the rooftop helipad 110 m away. Mean
confidence is the best matching detection's score, 0 where missed.

The probe is the paper's detection-confidence measure at the extreme start (40, 40, -120 m), level,
heading 0: the matched detection's confidence (0 when missed), averaged over a few noise draws.
The ``sitl.camera`` import is deferred: the ground station uses the renderer as a library here
only to score perception offline; flights still go through the processes and links.
"""

from __future__ import annotations

import logging

import numpy as np

from companion.perception.boxes import box_iou_np

log = logging.getLogger(__name__)

ALTITUDE_BANDS_M = ((5.0, 20.0), (20.0, 40.0), (40.0, 60.0), (60.0, 80.0), (80.0, 100.0), (100.0, 120.0))
HORIZONTAL_RANGE_M = 40.0
MATCH_IOU = 0.5
MIN_VISIBLE_FRACTION = 0.5
PROBE_POS_NED_M = (40.0, 40.0, -120.0)
PROBE_FRAMES = 5
NOT_BANDS = ("all", "probe", "conf_sweep")  # keys of a condition's results that are not altitude bands


def band_name(band_m: tuple[float, float]) -> str:
    return f"{band_m[0]:.0f}-{band_m[1]:.0f}m"


def sample_poses(n: int, band_m: tuple[float, float], seed: int) -> list[tuple[np.ndarray, float]]:
    """n (pos_ned_m, yaw_rad) poses above the pad at local (0, 0, 0)."""
    rng = np.random.default_rng([seed, int(band_m[0] * 10), int(band_m[1] * 10), 0x5F])
    out = []
    for _ in range(n):
        ne = rng.uniform(-HORIZONTAL_RANGE_M, HORIZONTAL_RANGE_M, 2)
        out.append((np.array([ne[0], ne[1], -rng.uniform(*band_m)]), float(rng.uniform(-np.pi, np.pi))))
    return out


def visible_fraction(cam, pos_ned_m: np.ndarray, quat_wxyz: np.ndarray, box_px) -> float:
    """Area of the clipped true box over that of the unclipped projection of the touchdown square."""
    if box_px is None:
        return 0.0
    pose = cam.pose(pos_ned_m, quat_wxyz)
    c = (np.asarray(cam.world.pad_corners_ned_m, dtype=np.float64) - pose.center_ned_m) @ pose.r_cam_ned.T
    if np.any(c[:, 2] <= 0.0):
        return 1.0  # a corner behind the lens: only at steep attitudes, never in these level poses
    p = cam.pinhole
    u, v = p.fx * c[:, 0] / c[:, 2] + p.cx, p.fy * c[:, 1] / c[:, 2] + p.cy
    full = (u.max() - u.min()) * (v.max() - v.min())
    return float((box_px[2] - box_px[0]) * (box_px[3] - box_px[1]) / max(full, 1e-9))


def score_frame(boxes: np.ndarray, scores: np.ndarray, truth_px, counted: bool) -> tuple[bool, float, int]:
    """(found, best matching confidence, false detections) of one frame's thresholded detections."""
    if truth_px is None or len(boxes) == 0:
        return False, 0.0, len(boxes)
    match = _matches(boxes, truth_px)
    best = float(scores[match].max()) if match.any() else 0.0
    fp = int((~match).sum()) + _duplicates(match)
    return (bool(match.any()) and counted), best if counted else 0.0, fp


def _matches(boxes: np.ndarray, truth_px) -> np.ndarray:
    """Which boxes match the true one (IoU >= MATCH_IOU)."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return box_iou_np(b, np.array(truth_px, dtype=np.float64))[:, 0] >= MATCH_IOU


def _duplicates(match: np.ndarray) -> int:
    """At most one detection is the pad; further matches (duplicates after NMS) are false detections."""
    return max(int(match.sum()) - 1, 0)


def false_on_pad(boxes: np.ndarray, truth_px, counted: bool) -> int:
    """How many of a frame's false detections (as ``score_frame`` charges them) are centred on the pad:
    a box around part of it (the marking) or a duplicate, not another object."""
    if truth_px is None or len(boxes) == 0 or not counted:
        return 0
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    match = _matches(b, truth_px)
    return int((_centred_in(b, truth_px) & ~match).sum()) + _duplicates(match)


def _centred_in(boxes: np.ndarray, box_px) -> np.ndarray:
    """Which of the (K,4) ``boxes`` have their centre inside ``box_px``."""
    cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
    return (box_px[0] <= cx) & (cx <= box_px[2]) & (box_px[1] <= cy) & (cy <= box_px[3])


def false_on_distractor(boxes: np.ndarray, truth_px, distractor_px) -> int:
    """How many of a frame's boxes that do not match the pad are centred on the rooftop helipad (the
    distractor's marked square, ``distractor_px``; 0 when it is out of view)."""
    if distractor_px is None or len(boxes) == 0:
        return 0
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    inside = _centred_in(b, distractor_px)
    if truth_px is not None:
        inside &= ~_matches(b, truth_px)
    return int(inside.sum())


def distractor_box(cam, pos_ned_m: np.ndarray, quat_wxyz: np.ndarray):
    """Image box of the rooftop helipad's marked square at this pose, None when out of view or absent."""
    from sitl.camera.geometry import polygon_box  # deferred: see the module docstring

    corners = cam.world.distractor_corners_ned_m
    return None if corners is None else polygon_box(cam.pinhole, cam.pose(pos_ned_m, quat_wxyz), corners)


class _Tally:
    def __init__(self) -> None:
        self.frames = self.in_view = self.tp = self.fp = self.fp_on_pad = self.fp_distractor = 0
        self.conf_sum = 0.0

    def add(
        self, counted: bool, found: bool, conf: float, fp: int, fp_on_pad: int, fp_distractor: int
    ) -> None:
        self.frames += 1
        self.in_view += counted
        self.tp += found
        self.fp += fp
        self.fp_on_pad += fp_on_pad
        self.fp_distractor += fp_distractor
        self.conf_sum += conf if counted else 0.0

    def summary(self) -> dict:
        nan = float("nan")
        return {
            "frames": self.frames,
            "frames_in_view": self.in_view,
            "recall": self.tp / self.in_view if self.in_view else nan,
            "precision": self.tp / (self.tp + self.fp) if self.tp + self.fp else 1.0,
            "false_per_frame": self.fp / self.frames if self.frames else nan,
            "false_on_pad_per_frame": self.fp_on_pad / self.frames if self.frames else nan,
            "false_on_distractor_per_frame": self.fp_distractor / self.frames if self.frames else nan,
            "mean_confidence": self.conf_sum / self.in_view if self.in_view else nan,
        }


def _detect(detector, image_bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    boxes, scores = detector.raw_candidates(image_bgr)
    return np.asarray(boxes, dtype=np.float64).reshape(-1, 4), np.asarray(scores, dtype=np.float64)


def size_gate_filter(boxes: np.ndarray, scores: np.ndarray, height_m: float, focal_px: float):
    """The companion's pad-size gate (``companion.perception.boxes.size_plausible`` with the companion's
    default ``pad_side_m`` and ``size_gate_ratio``) applied to one frame's detections seen from
    ``height_m``: what the companion's tracker is given."""
    from companion.config import DetectorConfig as CompanionDetectorConfig
    from companion.perception.boxes import size_plausible

    d = CompanionDetectorConfig()
    keep = np.array(
        [size_plausible(tuple(b), height_m, focal_px, d.pad_side_m, d.size_gate_ratio) for b in boxes],
        dtype=bool,
    ).reshape(-1)
    return boxes[keep], scores[keep]


class CompanionView:
    """The detections the companion's tracker is given on a frame it sees for the first time or tracks:
    the plain detector's, through the pad-size gate (and the pad hint, ``hint``, a
    :class:`companion.perception.pad_hint.PadHint`, if the companion is given one), when one of them is at
    least ``below_px`` on its shorter side (a pad the companion tracks with the plain detector); otherwise
    the search step's (``search``, a :class:`companion.perception.tiled.TiledDetector`), gated the same
    way, as the companion does while nothing is tracked, the target is small or the plain detector missed
    it (``companion/app.py``, ``_searching``). ``merge``: (IoU, nested share) with which the boxes left
    are merged as the companion merges the boxes of one pad, None for none; the gates are the
    companion's own (``companion.perception.gates.gate_detections``).
    ``searched`` counts the frames that went to the search, ``hint_rejected`` the detections the hint
    took away, ``merged`` those merged into a better one; ``search`` None (the companion has none:
    search_tiles 0, or an ensemble) leaves the plain detector."""

    def __init__(self, detector, search, below_px: float, hint=None, merge=None) -> None:
        self.detector, self.search, self.below_px, self.hint = detector, search, float(below_px), hint
        from companion.config import DetectorConfig as CompanionDetectorConfig

        d = CompanionDetectorConfig()  # the companion's size gate, read once rather than on every frame
        self.merge, self.size_gate = merge, (d.pad_side_m, d.size_gate_ratio)
        self.searched = self.frames = self.hint_rejected = self.merged = 0

    def _gated(self, detector, image_bgr: np.ndarray, cam, pos_ned_m: np.ndarray, quat_wxyz):
        from companion.perception.gates import gate_detections

        g = gate_detections(*_detect(detector, image_bgr), cam.pinhole, quat_wxyz, pos_ned_m,
                            float(-pos_ned_m[2]), *self.size_gate, self.hint, self.merge)  # fmt: skip
        self.hint_rejected += g.hint_rejected
        self.merged += g.merged
        return g.boxes, g.scores

    def detect_gated(self, image_bgr: np.ndarray, cam, pos_ned_m: np.ndarray, quat_wxyz):
        self.frames += 1
        b, s = self._gated(self.detector, image_bgr, cam, pos_ned_m, quat_wxyz)
        if self.search is None or (
            len(b) and (np.minimum(b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]) >= self.below_px).any()
        ):
            return b, s
        self.searched += 1
        return self._gated(self.search, image_bgr, cam, pos_ned_m, quat_wxyz)


def companion_view(detector, hint=None, merge: bool = True) -> CompanionView:
    """:class:`CompanionView` of ``detector`` with the companion's default search step
    (:func:`companion.perception.tiled.search_detector`) and ``search_below_px``, and ``hint`` (a
    :class:`companion.perception.pad_hint.PadHint`, or None: the companion is not told where the pad is),
    merging the boxes of one pad with the companion's defaults (``merge_iou``, ``merge_nested_ios``)
    unless ``merge`` is False."""
    from companion.config import DetectorConfig as CompanionDetectorConfig
    from companion.perception.tiled import search_detector

    d = CompanionDetectorConfig()
    pair = (d.merge_iou, d.merge_nested_ios) if merge else None
    return CompanionView(detector, search_detector(d, detector), d.search_below_px, hint, pair)


def _detect_gated(detector, image_bgr: np.ndarray, cam, pos_ned_m: np.ndarray, quat_wxyz, size_gate: bool):
    if isinstance(detector, CompanionView):
        return detector.detect_gated(image_bgr, cam, pos_ned_m, quat_wxyz)
    boxes, scores = _detect(detector, image_bgr)
    if size_gate and len(boxes):
        boxes, scores = size_gate_filter(boxes, scores, float(-pos_ned_m[2]), cam.pinhole.fx)
    return boxes, scores


def still_view(cam, pos_ned_m: np.ndarray, quat_wxyz: np.ndarray, t_s: float, integrator=None):
    """(frame, image to detect on) at one pose: the camera's frame at ``t_s``; with an ``integrator``
    (:class:`companion.perception.integrate.DarkFrameIntegrator`), what it makes of the camera's
    consecutive frames up to that one from the same still pose (at the camera's rate, ending at ``t_s``)."""
    if integrator is None or not integrator.enabled:
        frame = cam.render(pos_ned_m, quat_wxyz, np.zeros(3), np.zeros(3), t_s)
        return frame, frame.image_bgr
    from companion.perception.integrate import Shot

    h = float(-pos_ned_m[2])
    q = tuple(float(v) for v in quat_wxyz)
    for j in range(integrator.frames - 1, -1, -1):
        frame = cam.render(pos_ned_m, quat_wxyz, np.zeros(3), np.zeros(3), t_s - j / cam.rate_hz)
        image, _ = integrator.push(Shot(frame.image_bgr, pos_ned_m, q, h), cam.pinhole)
    return frame, image


def probe_confidence(
    detector, cam, n_frames: int = PROBE_FRAMES, integrator=None, size_gate: bool = False
) -> dict:
    """The paper's probe: the pad's detection confidence seen from (40, 40, -120 m), level, heading 0."""
    from sitl.camera import euler_to_quat  # deferred: see the module docstring

    q = euler_to_quat(0.0, 0.0, 0.0)
    pos = np.array(PROBE_POS_NED_M)
    confs, fps, box = [], 0, None
    for k in range(n_frames):
        frame, image = still_view(cam, pos, q, _pose_time_s(k, cam, integrator), integrator)
        box = frame.pad_box_px
        found, conf, fp = score_frame(
            *_detect_gated(detector, image, cam, pos, q, size_gate), box, box is not None
        )
        confs.append(conf)
        fps += fp
    return {
        "pos_ned_m": list(PROBE_POS_NED_M),
        "pad_box_px": list(box) if box else None,
        "confidence": float(np.mean(confs)),
        "found_fraction": float(np.mean([c > 0 for c in confs])),
        "false_per_frame": fps / n_frames,
    }


def evaluate_on_sitl_frames(
    detector,
    conditions: list[str],
    frames_per_band: int,
    seed: int = 0,
    bands_m: tuple[tuple[float, float], ...] = ALTITUDE_BANDS_M,
    world_seed: int | None = None,
    probe: bool = True,
    integrate_frames: int = 0,
    size_gate: bool = False,
    conf_sweep: tuple[float, ...] = (),
) -> dict:
    """{condition: {band: summary, 'all': summary, 'probe': probe}}; summary as :meth:`_Tally.summary`.

    ``world_seed`` overrides configs/world.yaml's layout seed (None keeps the project's town).
    ``integrate_frames`` N > 1: each pose is held for N camera frames and the detector looks at what the
    companion's dark-frame integration (companion/perception/integrate.py, its default settings) makes
    of them; frames that are not dark pass unchanged, as in flight. ``size_gate``: score only the
    detections the companion's pad-size gate keeps at the pose's height (:func:`size_gate_filter`).
    ``conf_sweep``: score floors (at or above the detector's own) at which the same detections are scored
    again; each condition then also has ``'conf_sweep': {floor: {band: summary, 'all': summary}}``, the
    recall and precision the detector trades against each other on these frames.
    """
    from sitl.camera import Camera, euler_to_quat  # deferred: see the module docstring

    overrides = None if world_seed is None else {"seed": int(world_seed)}
    cam = Camera.from_config(condition=conditions[0], seed=seed, world_overrides=overrides)
    results: dict[str, dict] = {}
    for cond in conditions:
        cam.set_condition(cond, seed)
        per_band, total = {}, _Tally()
        sweep = {
            f"{t:.2f}": {band_name(b): _Tally() for b in bands_m} | {"all": _Tally()} for t in conf_sweep
        }
        integrator = _integrator(integrate_frames)
        for band in bands_m:
            tally = _Tally()
            for k, (pos, yaw) in enumerate(sample_poses(frames_per_band, band, seed)):
                q = euler_to_quat(0.0, 0.0, yaw)
                frame, image = still_view(cam, pos, q, _pose_time_s(k, cam, integrator), integrator)
                counted = visible_fraction(cam, pos, q, frame.pad_box_px) >= MIN_VISIBLE_FRACTION
                dets = _detect_gated(detector, image, cam, pos, q, size_gate)
                found, conf, fp = score_frame(*dets, frame.pad_box_px, counted)
                on_pad = false_on_pad(dets[0], frame.pad_box_px, counted)
                dbox = distractor_box(cam, pos, q)
                on_d = false_on_distractor(dets[0], frame.pad_box_px, dbox)
                tally.add(counted, found, conf, fp, on_pad, on_d)
                total.add(counted, found, conf, fp, on_pad, on_d)
                for t in conf_sweep:
                    keep = dets[1] >= t
                    above = dets[0][keep], dets[1][keep]
                    args = (counted, *score_frame(*above, frame.pad_box_px, counted))
                    args += (false_on_pad(above[0], frame.pad_box_px, counted),)
                    args += (false_on_distractor(above[0], frame.pad_box_px, dbox),)
                    for name in (band_name(band), "all"):
                        sweep[f"{t:.2f}"][name].add(*args)
            per_band[band_name(band)] = tally.summary()
        per_band["all"] = total.summary()
        if conf_sweep:
            per_band["conf_sweep"] = {
                t: {k: v.summary() for k, v in tallies.items()} for t, tallies in sweep.items()
            }
        if probe:
            per_band["probe"] = probe_confidence(
                detector, cam, integrator=_integrator(integrate_frames), size_gate=size_gate
            )
        results[cond] = per_band
        log.info(
            "SITL frames %s: recall %.2f, precision %.2f, mean confidence %.2f",
            cond,
            per_band["all"]["recall"],
            per_band["all"]["precision"],
            per_band["all"]["mean_confidence"],
        )
    return results


def _integrator(frames: int):
    """The companion's dark-frame integration with its default settings, None when ``frames`` <= 1."""
    if frames <= 1:
        return None
    from companion.config import DetectorConfig as CompanionDetectorConfig
    from companion.perception.integrate import DarkFrameIntegrator

    d = CompanionDetectorConfig()
    return DarkFrameIntegrator(frames, d.integrate_dark_below, d.integrate_max_shift_px, d.integrate_white)


def _pose_time_s(k: int, cam, integrator) -> float:
    """Camera time of pose k's (last) frame: 0.1 k s for single frames; integrated poses take N frames
    each, one after the other, so no two poses share a frame time."""
    if integrator is None:
        return 0.1 * k
    n = integrator.frames
    return (k * n + n - 1) / cam.rate_hz


def format_table(results: dict, key: str = "recall", probe: bool = False) -> str:
    """A markdown table of one figure per band (rows) and condition (columns); ``probe`` adds the probe's
    confidence as a last row."""
    conds = list(results)
    bands = [b for b in next(iter(results.values())) if b not in NOT_BANDS]
    lines = [f"| {key} | " + " | ".join(conds) + " |", "|---" * (len(conds) + 1) + "|"]
    for b in [*bands, "all"]:
        lines.append(f"| {b} | " + " | ".join(f"{results[c][b][key]:.2f}" for c in conds) + " |")
    if probe and all("probe" in results[c] for c in conds):
        lines.append(
            "| probe conf. | " + " | ".join(f"{results[c]['probe']['confidence']:.2f}" for c in conds) + " |"
        )
    return "\n".join(lines)


def format_sweep(results: dict) -> str:
    """A markdown table per condition of recall per band, precision and false detections per frame at
    each score floor of ``conf_sweep``."""
    out = []
    for cond, per_band in results.items():
        sweep = per_band.get("conf_sweep")
        if not sweep:
            continue
        bands = [b for b in per_band if b not in NOT_BANDS]
        out.append(f"{cond}: recall per band, precision and false detections per frame by score floor")
        out.append(
            "| floor | "
            + " | ".join(bands)
            + " | precision | false / frame | on the pad | on the distractor |"
        )
        out.append("|---" * (len(bands) + 5) + "|")
        for t, s in sweep.items():
            a = s["all"]
            cells = [f"{s[b]['recall']:.2f}" for b in bands]
            cells += [f"{a[k]:.2f}" for k in ("precision", "false_per_frame", "false_on_pad_per_frame")]
            cells.append(f"{a['false_on_distractor_per_frame']:.2f}")
            out.append(f"| {t} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)
