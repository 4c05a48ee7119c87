"""Detection metrics: COCO mAP50 and mAP50-95 through pycocotools, precision/recall at one threshold.

All boxes are (x0, y0, x1, y1) pixel corners, one array per image. mAP uses every detection (the
caller predicts with a low threshold, 0.001 as YOLO's val does); precision and recall use the
detections at or above ``conf_threshold``, matched greedily (best score first) at IoU >= 0.5.
"""

from __future__ import annotations

import contextlib
import io
import logging

import numpy as np
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from companion.perception.boxes import box_iou_np

log = logging.getLogger(__name__)


def _to_coco(gts: list[np.ndarray]) -> COCO:
    images, anns = [], []
    for i, g in enumerate(gts):
        images.append({"id": i + 1, "width": 1, "height": 1})
        for b in np.asarray(g, dtype=np.float64).reshape(-1, 4):
            w, h = float(b[2] - b[0]), float(b[3] - b[1])
            anns.append(
                {
                    "id": len(anns) + 1,
                    "image_id": i + 1,
                    "category_id": 1,
                    "bbox": [float(b[0]), float(b[1]), w, h],
                    "area": w * h,
                    "iscrowd": 0,
                }
            )
    coco = COCO()
    coco.dataset = {"images": images, "annotations": anns, "categories": [{"id": 1, "name": "helipad"}]}
    with contextlib.redirect_stdout(io.StringIO()):
        coco.createIndex()
    return coco


def coco_map(gts: list[np.ndarray], dets: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    """(mAP50, mAP50-95) of ``dets`` [(boxes (K,4), scores (K,)) per image] against ``gts``."""
    if len(gts) != len(dets):
        raise ValueError(f"coco_map: {len(gts)} ground-truth images but {len(dets)} detection lists")
    if sum(len(np.asarray(g).reshape(-1, 4)) for g in gts) == 0:
        log.warning("coco_map: no ground-truth boxes at all; mAP is undefined, reporting 0")
        return 0.0, 0.0
    results = [
        {
            "image_id": i + 1,
            "category_id": 1,
            "bbox": [float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])],
            "score": float(s),
        }
        for i, (bs, ss) in enumerate(dets)
        for b, s in zip(bs, ss, strict=True)
    ]
    if not results:
        return 0.0, 0.0
    gt = _to_coco(gts)
    with contextlib.redirect_stdout(io.StringIO()):
        dt = gt.loadRes(results)
        ev = COCOeval(gt, dt, iouType="bbox")
        ev.params.maxDets = [1, 10, 100]
        ev.evaluate()
        ev.accumulate()
        ev.summarize()
    map50_95, map50 = float(ev.stats[0]), float(ev.stats[1])
    return max(map50, 0.0), max(map50_95, 0.0)


def precision_recall(
    gts: list[np.ndarray],
    dets: list[tuple[np.ndarray, np.ndarray]],
    conf_threshold: float,
    iou_threshold: float = 0.5,
) -> tuple[float, float]:
    """Precision and recall of the detections scoring >= ``conf_threshold`` (1.0 where undefined: no claims)."""
    tp = fp = n_gt = 0
    for g, (bs, ss) in zip(gts, dets, strict=True):
        g = np.asarray(g, dtype=np.float64).reshape(-1, 4)
        n_gt += len(g)
        keep = np.asarray(ss) >= conf_threshold
        bs = np.asarray(bs).reshape(-1, 4)[keep]
        order = np.argsort(-np.asarray(ss)[keep], kind="stable")
        matched = np.zeros(len(g), dtype=bool)
        ious = box_iou_np(bs, g) if len(g) else np.zeros((len(bs), 0))
        for d in order:
            cand = np.where(~matched & (ious[d] >= iou_threshold))[0] if len(g) else []
            if len(cand):
                matched[cand[np.argmax(ious[d, cand])]] = True
                tp += 1
            else:
                fp += 1
    precision = tp / (tp + fp) if tp + fp else 1.0
    recall = tp / n_gt if n_gt else 1.0
    return float(precision), float(recall)
