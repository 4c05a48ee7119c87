"""SORT: Simple Online and Realtime Tracking (Bewley et al., 2016), in one file.

A constant-velocity Kalman filter per track in box space ``[u, v, s, r]`` (centre, area, aspect ratio;
aspect held constant), Hungarian assignment on IoU (scipy), and the paper's life cycle: a track is
*confirmed* after ``min_hits`` matches and deleted after ``max_age`` frames without one. Unlike the
reference implementation, track ids are counted per ``Sort`` instance, not in a class attribute, so two
trackers (two vehicles, two tests) never share ids.

``TargetSelector`` picks the landing target: the confirmed track nearest the image centre at
acquisition, held (by id) until that track is lost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

Box = tuple[float, float, float, float]


# --- pure helpers --------------------------------------------------------------------------------


def iou_matrix(boxes_a: np.ndarray, boxes_b: np.ndarray) -> np.ndarray:
    """IoU of every box in ``boxes_a`` (N, 4) against ``boxes_b`` (M, 4), xyxy pixels -> (N, M)."""
    a = np.asarray(boxes_a, dtype=float).reshape(-1, 4)[:, None, :]
    b = np.asarray(boxes_b, dtype=float).reshape(-1, 4)[None, :, :]
    ix0, iy0 = np.maximum(a[..., 0], b[..., 0]), np.maximum(a[..., 1], b[..., 1])
    ix1, iy1 = np.minimum(a[..., 2], b[..., 2]), np.minimum(a[..., 3], b[..., 3])
    inter = np.clip(ix1 - ix0, 0, None) * np.clip(iy1 - iy0, 0, None)
    area_a = (a[..., 2] - a[..., 0]) * (a[..., 3] - a[..., 1])
    area_b = (b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1])
    union = area_a + area_b - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def box_to_z(box: np.ndarray) -> np.ndarray:
    """xyxy -> measurement ``[u, v, s, r]`` (centre x, centre y, area, aspect w/h)."""
    w, h = box[2] - box[0], box[3] - box[1]
    return np.array([box[0] + w / 2.0, box[1] + h / 2.0, w * h, w / max(h, 1e-9)])


def x_to_box(x: np.ndarray) -> np.ndarray:
    """Kalman state (first four entries ``[u, v, s, r]``) -> xyxy."""
    s, r = max(float(x[2]), 1e-9), max(float(x[3]), 1e-9)
    w = np.sqrt(s * r)
    h = s / w
    return np.array([x[0] - w / 2.0, x[1] - h / 2.0, x[0] + w / 2.0, x[1] + h / 2.0])


def associate(
    dets: np.ndarray, preds: np.ndarray, iou_threshold: float
) -> tuple[list[tuple[int, int]], list[int], list[int]]:
    """Hungarian assignment maximising IoU. Returns (matches (det, trk), unmatched dets, unmatched trks)."""
    if len(preds) == 0 or len(dets) == 0:
        return [], list(range(len(dets))), list(range(len(preds)))
    iou = iou_matrix(dets, preds)
    rows, cols = linear_sum_assignment(-iou)
    matches = [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if iou[r, c] >= iou_threshold]
    matched_d = {m[0] for m in matches}
    matched_t = {m[1] for m in matches}
    return (
        matches,
        [d for d in range(len(dets)) if d not in matched_d],
        [t for t in range(len(preds)) if t not in matched_t],
    )


# --- one track -------------------------------------------------------------------------------------


class KalmanBoxTrack:
    """A constant-velocity Kalman filter on ``[u, v, s, r, du, dv, ds]`` (one step = one frame).

    Noise values are SORT's but for one: the measurement noise R trusts the box centre (variance 1)
    more than its area and aspect (10); the velocities are unobserved at birth, so their initial
    variance P is large (1e4, the rest 10); the process noise Q is 1 on u, v, s, 1e-2 on du, dv and
    1e-4 on ds, as in SORT, but 1e-2 on the aspect ratio r where SORT has 1, so the aspect is held
    nearly constant.
    """

    _F = np.eye(7) + np.eye(7, k=4)  # u, v, s += du, dv, ds
    _H = np.eye(4, 7)

    def __init__(self, box: np.ndarray, track_id: int, confidence: float, box_std_px: float | None):
        self.id = track_id
        self.x = np.zeros(7)
        self.x[:4] = box_to_z(box)
        self.P = np.diag([10.0, 10.0, 10.0, 10.0, 1e4, 1e4, 1e4])
        self.Q = np.diag([1.0, 1.0, 1.0, 1e-2, 1e-2, 1e-2, 1e-4])
        self.R = np.diag([1.0, 1.0, 10.0, 10.0])
        self.hits = 1
        self.hit_streak = 1
        self.time_since_update = 0
        self.age = 0
        self.confidence = confidence
        self.box_std_px = box_std_px

    def predict(self) -> np.ndarray:
        if self.x[2] + self.x[6] <= 0:  # area must stay positive
            self.x[6] = 0.0
        self.x = self._F @ self.x
        self.P = self._F @ self.P @ self._F.T + self.Q
        self.age += 1
        if self.time_since_update > 0:
            self.hit_streak = 0
        self.time_since_update += 1
        return x_to_box(self.x)

    def update(self, box: np.ndarray, confidence: float, box_std_px: float | None) -> None:
        self.time_since_update = 0
        self.hits += 1
        self.hit_streak += 1
        self.confidence = confidence
        self.box_std_px = box_std_px
        y = box_to_z(box) - self._H @ self.x
        S = self._H @ self.P @ self._H.T + self.R
        K = self.P @ self._H.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        self.P = (np.eye(7) - K @ self._H) @ self.P

    @property
    def box(self) -> np.ndarray:
        return x_to_box(self.x)


# --- the tracker -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Track:
    """A track as reported to callers: box in pixels (xyxy), and whether it is confirmed."""

    track_id: int
    box_xyxy_px: Box
    confidence: float
    box_std_px: float | None
    confirmed: bool
    time_since_update: int


class Sort:
    """Multi-object tracker.

    Contract: call ``update(detections)`` once per camera frame, *also* with an empty list when the
    detector saw nothing, so tracks age. ``detections`` is a sequence of
    ``(box_xyxy_px, confidence, box_std_px)``; the result lists live tracks (confirmed or not).
    A track is confirmed once it has ``min_hits`` consecutive matches and it stays confirmed while it
    coasts on its prediction, up to ``max_age`` frames without a match, so a target survives missed
    detections. (SORT also confirms everything during the tracker's first ``min_hits`` frames; that
    would let a single false positive steer the aircraft, so it is left out.)
    """

    def __init__(self, max_age: int = 10, min_hits: int = 3, iou_threshold: float = 0.3):
        if max_age < 1 or min_hits < 1 or not 0.0 < iou_threshold < 1.0:
            raise ValueError(
                f"Sort: need max_age >= 1, min_hits >= 1, 0 < iou_threshold < 1; "
                f"got {max_age}, {min_hits}, {iou_threshold}"
            )
        self.max_age = max_age
        self.min_hits = min_hits
        self.iou_threshold = iou_threshold
        self._tracks: list[KalmanBoxTrack] = []
        self._confirmed_ids: set[int] = set()
        self._next_id = 1

    def reset(self) -> None:
        self._tracks.clear()
        self._confirmed_ids.clear()

    def update(self, detections: list[tuple[Box, float, float | None]]) -> list[Track]:
        preds = np.array([t.predict() for t in self._tracks]).reshape(-1, 4)
        finite = np.all(np.isfinite(preds), axis=1)
        self._tracks = [t for t, ok in zip(self._tracks, finite, strict=True) if ok]
        preds = preds[finite]
        dets = np.array([d[0] for d in detections], dtype=float).reshape(-1, 4)
        matches, new_dets, _ = associate(dets, preds, self.iou_threshold)
        for d, t in matches:
            self._tracks[t].update(dets[d], float(detections[d][1]), detections[d][2])
        for d in new_dets:
            self._tracks.append(
                KalmanBoxTrack(dets[d], self._next_id, float(detections[d][1]), detections[d][2])
            )
            self._next_id += 1
        out: list[Track] = []
        alive: list[KalmanBoxTrack] = []
        for t in self._tracks:
            if t.time_since_update > self.max_age:
                self._confirmed_ids.discard(t.id)
                continue
            alive.append(t)
            if t.time_since_update == 0 and t.hit_streak >= self.min_hits:
                self._confirmed_ids.add(t.id)
            b = t.box
            out.append(
                Track(
                    track_id=t.id,
                    box_xyxy_px=(float(b[0]), float(b[1]), float(b[2]), float(b[3])),
                    confidence=t.confidence,
                    box_std_px=t.box_std_px,
                    confirmed=t.id in self._confirmed_ids,
                    time_since_update=t.time_since_update,
                )
            )
        self._tracks = alive
        return out


class TargetSelector:
    """Locks on to one track: the confirmed one nearest the image centre, held until it disappears."""

    def __init__(self) -> None:
        self.target_id: int | None = None

    def reset(self) -> None:
        self.target_id = None

    def select(self, tracks: list[Track], centre_px: tuple[float, float]) -> Track | None:
        if self.target_id is not None:
            for t in tracks:
                if t.track_id == self.target_id:
                    return t
            self.target_id = None
        confirmed = [t for t in tracks if t.confirmed and t.time_since_update == 0]
        if not confirmed:
            return None

        def dist2(t: Track) -> float:
            b = t.box_xyxy_px
            return ((b[0] + b[2]) / 2 - centre_px[0]) ** 2 + ((b[1] + b[3]) / 2 - centre_px[1]) ** 2

        best = min(confirmed, key=dist2)
        self.target_id = best.track_id
        return best
