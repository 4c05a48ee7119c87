"""Test-time tiling: the search step while nothing is tracked, when the pad may be only a few pixels wide.

A 448-px frame shrunk to the 192-px network input shows a 20 m pad seen from 120 m at about 16 px.
:class:`TiledDetector` runs the network once on the whole frame and once on each of ``tiles x tiles``
overlapping crops (each resized to the input, so about 1.75x magnified for 2 x 2 on 448 px), all in one
batch, maps the crops' boxes back, drops those cut by a crop's inner edge (the whole frame or a
neighbouring crop sees that object whole) and merges everything with NMS. It costs one forward pass
per crop more (batched: 5 images for 2 x 2); the companion uses it while acquiring and while the target
is small. Given a ``focus`` box (a target already tracked), it looks instead at the whole frame and one
crop of the tiles' size centred on that box (2 images): the same magnification where the pad is.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from companion.perception.boxes import nms
from companion.perception.detector import Detection, Detector

log = logging.getLogger(__name__)
EDGE_MARGIN_PX = 2.0  # a box this close to a crop's inner edge is taken as cut by it


def crop_windows(width: int, height: int, tiles: int, overlap: float) -> list[tuple[int, int, int, int]]:
    """(x0, y0, x1, y1) of ``tiles x tiles`` square-ish crops overlapping by ``overlap`` of their side."""
    tw = int(round(width / (tiles - (tiles - 1) * overlap)))
    th = int(round(height / (tiles - (tiles - 1) * overlap)))
    xs = np.linspace(0, width - tw, tiles).round().astype(int)
    ys = np.linspace(0, height - th, tiles).round().astype(int)
    return [(int(x), int(y), int(x) + tw, int(y) + th) for y in ys for x in xs]


def focus_window(
    width: int, height: int, tiles: int, overlap: float, box: tuple[float, float, float, float]
) -> tuple[int, int, int, int]:
    """One crop of the tiles' size (see :func:`crop_windows`) centred on ``box``, shifted to lie in the frame."""
    tw = min(width, int(round(width / (tiles - (tiles - 1) * overlap))))
    th = min(height, int(round(height / (tiles - (tiles - 1) * overlap))))
    cx, cy = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    x0 = int(np.clip(round(cx - tw / 2), 0, width - tw))
    y0 = int(np.clip(round(cy - th / 2), 0, height - th))
    return (x0, y0, x0 + tw, y0 + th)


class TiledDetector:
    """``raw_candidates``/``detect`` of a :class:`Detector` over the whole frame plus overlapping crops."""

    def __init__(
        self, detector: Detector, tiles: int = 2, overlap: float = 0.25, conf_threshold: float | None = None
    ) -> None:
        """``conf_threshold``: the search's own score floor (None: the detector's); more looks at a
        frame find more clutter, which scores lower than a pad (0.25-0.45 against 0.83-0.94 by day)."""
        if tiles < 2:
            raise ValueError(f"tiles must be >= 2 (1 is the plain detector), got {tiles}")
        if not 0.0 <= overlap < 1.0:
            raise ValueError(f"overlap must lie in [0, 1), got {overlap}")
        self.detector = detector
        self.cfg = detector.cfg
        self.tiles = tiles
        self.overlap = overlap
        self.conf_threshold = detector.cfg.conf_threshold if conf_threshold is None else float(conf_threshold)
        self._no_lift = detector.with_config(low_light_below=0.0)  # the frame is lifted once, as a whole

    def windows(
        self, width: int, height: int, focus: tuple[float, float, float, float] | None = None
    ) -> list[tuple[int, int, int, int]]:
        """The whole frame, then the tiles, or (with ``focus``) the one crop around it."""
        crops = (
            [focus_window(width, height, self.tiles, self.overlap, focus)]
            if focus is not None
            else crop_windows(width, height, self.tiles, self.overlap)
        )
        return [(0, 0, width, height), *crops]

    def raw_candidates(
        self,
        image_bgr: np.ndarray,
        conf_threshold: float | None = None,
        focus: tuple[float, float, float, float] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Merged boxes (K,4) in the frame's pixels and scores (K,), best first; ``focus``: a box (frame
        pixels) to look at through one crop instead of the tiles."""
        s = self.cfg.input_size_px
        conf_threshold = self.conf_threshold if conf_threshold is None else conf_threshold
        h, w = image_bgr.shape[:2]
        lifted = self.detector.low_light(image_bgr)
        windows = self.windows(w, h, focus)
        batch = np.stack(
            [
                cv2.resize(lifted[y0:y1, x0:x1], (s, s), interpolation=cv2.INTER_AREA)
                for x0, y0, x1, y1 in windows
            ]
        )
        boxes, scores = [], []
        for k, ((x0, y0, x1, y1), (b, sc)) in enumerate(
            zip(windows, self._no_lift.raw_candidates_batch(batch, conf_threshold), strict=True)
        ):
            b = b * np.array([(x1 - x0) / s, (y1 - y0) / s] * 2) + np.array(
                [x0, y0, x0, y0], dtype=np.float64
            )
            if k:  # a crop: drop boxes cut by one of its inner edges
                cut = np.zeros(len(b), dtype=bool)
                if x0 > 0:
                    cut |= b[:, 0] <= x0 + EDGE_MARGIN_PX
                if y0 > 0:
                    cut |= b[:, 1] <= y0 + EDGE_MARGIN_PX
                if x1 < w:
                    cut |= b[:, 2] >= x1 - EDGE_MARGIN_PX
                if y1 < h:
                    cut |= b[:, 3] >= y1 - EDGE_MARGIN_PX
                b, sc = b[~cut], sc[~cut]
            boxes.append(b)
            scores.append(sc)
        all_b, all_s = np.concatenate(boxes).reshape(-1, 4), np.concatenate(scores)
        keep = nms(all_b, all_s, self.cfg.nms_iou, self.cfg.max_detections)
        return all_b[keep], all_s[keep]

    def detect(
        self, image_bgr: np.ndarray, focus: tuple[float, float, float, float] | None = None
    ) -> list[Detection]:
        boxes, scores = self.raw_candidates(image_bgr, focus=focus)
        return [Detection(tuple(float(v) for v in b), float(s)) for b, s in zip(boxes, scores, strict=True)]


def search_detector(d, detector) -> TiledDetector | None:
    """The companion's search step over ``detector`` for its detector settings ``d``
    (``companion.config.DetectorConfig``: ``search_tiles``, ``search_min_confidence``), None when off; an
    ensemble has no batched raw candidates to tile, so it searches with the plain detector (logged)."""
    if d.search_tiles == 0:
        return None
    if not hasattr(detector, "raw_candidates_batch"):
        log.warning("detector.search_tiles %d: %s cannot be tiled; searching with the plain detector",
                    d.search_tiles, type(detector).__name__)  # fmt: skip
        return None
    return TiledDetector(detector, d.search_tiles, conf_threshold=d.search_min_confidence)
