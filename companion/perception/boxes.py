"""Box helpers in (x0, y0, x1, y1) pixel corners: IoU, GIoU and greedy NMS (no torchvision here)."""

from __future__ import annotations

import numpy as np
import torch


def _overlaps(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairwise intersection areas (N,M) of (N,4) and (M,4) corner boxes, and their areas (N,), (M,)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    lt = np.maximum(a[:, None, :2], b[None, :, :2])
    rb = np.minimum(a[:, None, 2:], b[None, :, 2:])
    inter = np.clip(rb - lt, 0.0, None).prod(axis=2)
    area_a = (a[:, 2] - a[:, 0]).clip(0) * (a[:, 3] - a[:, 1]).clip(0)
    area_b = (b[:, 2] - b[:, 0]).clip(0) * (b[:, 3] - b[:, 1]).clip(0)
    return inter, area_a, area_b


def box_iou_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise IoU of (N,4) and (M,4) corner boxes -> (N,M)."""
    inter, area_a, area_b = _overlaps(a, b)
    union = area_a[:, None] + area_b[None, :] - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def giou_aligned(
    pred: torch.Tensor, target: torch.Tensor, eps: float = 1e-7
) -> tuple[torch.Tensor, torch.Tensor]:
    """IoU and generalised IoU of matched (N,4) corner boxes -> two (N,) tensors."""
    lt = torch.maximum(pred[:, :2], target[:, :2])
    rb = torch.minimum(pred[:, 2:], target[:, 2:])
    inter = (rb - lt).clamp(min=0).prod(dim=1)
    area_p = (pred[:, 2:] - pred[:, :2]).clamp(min=0).prod(dim=1)
    area_t = (target[:, 2:] - target[:, :2]).clamp(min=0).prod(dim=1)
    union = area_p + area_t - inter + eps
    iou = inter / union
    hull = (torch.maximum(pred[:, 2:], target[:, 2:]) - torch.minimum(pred[:, :2], target[:, :2])).prod(
        dim=1
    ) + eps
    return iou, iou - (hull - union) / hull


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, max_keep: int) -> np.ndarray:
    """Greedy non-maximum suppression; returns kept indices, highest score first (stable on ties)."""
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    while order.size and len(keep) < max_keep:
        i = int(order[0])
        keep.append(i)
        if order.size == 1:
            break
        ious = box_iou_np(boxes[i : i + 1], boxes[order[1:]])[0]
        order = order[1:][ious <= iou_threshold]
    return np.asarray(keep, dtype=np.int64)


def box_ios_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pairwise intersection over the smaller box's area of (N,4) and (M,4) corner boxes -> (N,M): 1
    where one box lies wholly inside the other, whatever their sizes (IoU is small for such a pair)."""
    inter, area_a, area_b = _overlaps(a, b)
    small = np.minimum(area_a[:, None], area_b[None, :])
    return np.where(small > 0, inter / np.where(small > 0, small, 1.0), 0.0)


def merge_same_pad(
    boxes: np.ndarray, scores: np.ndarray, iou_threshold: float, nested_ios: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes of one pad merged into one: (K,4) boxes, (K,) scores and (K,) index of each group's best box.

    The best remaining box takes every other box that overlaps it by more than ``iou_threshold`` IoU
    or, with ``nested_ios`` > 0, of which that share of the smaller one lies inside the other (the
    pad's marking boxed inside the pad, the pad inside its pavement). The group becomes one box with
    its best score, centred where its best box is and as wide and tall as the score-weighted mean of
    its boxes: a box too tight and one too loose on the same pad bracket its extent, but pavement is
    seldom centred on the pad it holds, so only the best box places it (averaging the centres as well
    put day landings 0.15 m farther from the pad centre on average: docs/design.md). Meant for boxes
    that already passed a size gate (boxes of a pad's size only), where nested boxes cannot be two
    pads. Best first, stable on ties."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    order = np.argsort(-s, kind="stable")
    out_b, out_s, best = [], [], []
    while order.size:
        i = int(order[0])
        same = box_iou_np(b[i : i + 1], b[order])[0] > iou_threshold
        if nested_ios > 0.0:
            same |= box_ios_np(b[i : i + 1], b[order])[0] >= nested_ios
        same[0] = True
        group = order[same]
        w = s[group]
        sides = b[group, 2:] - b[group, :2]
        size = (sides * w[:, None]).sum(axis=0) / w.sum() if w.sum() > 0 else sides[0]
        centre = 0.5 * (b[i, :2] + b[i, 2:])
        out_b.append(np.concatenate([centre - 0.5 * size, centre + 0.5 * size]))
        out_s.append(s[i])
        best.append(i)
        order = order[~same]
    return (
        np.asarray(out_b, dtype=np.float64).reshape(-1, 4),
        np.asarray(out_s, dtype=np.float64),
        np.asarray(best, dtype=np.int64),
    )


def ground_side_m(box: tuple[float, float, float, float], height_m: float, focal_px: float) -> float:
    """The longer side of ``box`` as a length on level ground ``height_m`` below a nadir camera [m]
    (the longer side, so a pad cut by the image's edge along one axis still measures its whole side)."""
    return max(box[2] - box[0], box[3] - box[1]) * height_m / focal_px


def size_plausible(
    box: tuple[float, float, float, float],
    height_m: float | None,
    focal_px: float,
    side_m: float,
    ratio: float,
) -> bool:
    """Whether ``box`` could be a pad of side ``side_m`` seen from ``height_m``: its ground side within a
    factor ``ratio`` of it. True when the gate is off (``side_m`` or ``ratio`` 0) or the height unknown."""
    if side_m <= 0 or ratio <= 0 or height_m is None or not height_m > 0:
        return True
    g = ground_side_m(box, height_m, focal_px)
    return side_m / ratio <= g <= side_m * ratio
