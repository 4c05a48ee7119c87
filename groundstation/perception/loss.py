"""Target assignment and loss for :class:`companion.perception.HelipadNet`.

Assignment (a centre prior, as in FCOS/YOLOX, without YOLOv8's task-aligned matching): a pad is
given to every level whose stride suits its longest side m (stride 8: m <= 96 px, 16: 64-192 px,
32: m >= 128 px); on those levels the positive cells are those whose centre lies inside the box and
within 2.5 strides of the box centre, plus always the cell holding the centre. A cell claimed by two
pads goes to the smaller. Loss: (1 - GIoU) on positive cells, and binary cross-entropy of every
cell's objectness against the IoU its box reaches (0 for negatives), both per positive cell.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from companion.perception.boxes import giou_aligned
from companion.perception.config import STRIDES_PX
from companion.perception.model import decode_boxes

LEVEL_SIDE_RANGE_PX = {8: (0.0, 96.0), 16: (64.0, 192.0), 32: (128.0, float("inf"))}
CENTRE_RADIUS_STRIDES = 2.5
BOX_LOSS_WEIGHT = 2.0


def assign_targets(
    boxes: np.ndarray, centres: np.ndarray, strides: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(K,4) px boxes -> positive mask (N,) and each positive cell's target box (N,4)."""
    n = centres.shape[0]
    pos = np.zeros(n, dtype=bool)
    target = np.zeros((n, 4), dtype=np.float32)
    if boxes.size == 0:
        return pos, target
    best_area = np.full(n, np.inf)
    for b in boxes:
        side = max(b[2] - b[0], b[3] - b[1])
        area = (b[2] - b[0]) * (b[3] - b[1])
        gc = np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2])
        for s in STRIDES_PX:
            lo, hi = LEVEL_SIDE_RANGE_PX[s]
            if not lo <= side <= hi:
                continue
            on_level = strides == s
            inside = (
                (centres[:, 0] > b[0])
                & (centres[:, 0] < b[2])
                & (centres[:, 1] > b[1])
                & (centres[:, 1] < b[3])
            )
            near = (np.abs(centres - gc) < CENTRE_RADIUS_STRIDES * s).all(axis=1)
            cand = on_level & inside & near
            holder = on_level & (np.abs(centres - gc) <= s / 2).all(axis=1)
            cand |= holder & ~cand & (np.cumsum(holder) == 1)  # exactly one centre cell
            take = cand & (area < best_area)
            pos |= take
            target[take] = b
            best_area[take] = area
    return pos, target


def detection_loss(
    raw: torch.Tensor, pos: torch.Tensor, target: torch.Tensor, centres: torch.Tensor, strides: torch.Tensor
) -> tuple[torch.Tensor, dict[str, float]]:
    """raw (B,N,5), pos (B,N) bool, target (B,N,4) px -> scalar loss and its parts for logging."""
    n_pos = max(int(pos.sum()), 1)
    obj_target = torch.zeros_like(raw[..., 0])
    box_loss = raw.new_zeros(())
    if pos.any():
        pred = decode_boxes(raw, centres, strides)[pos]
        iou, giou = giou_aligned(pred, target[pos])
        box_loss = (1.0 - giou).sum() / n_pos
        obj_target = obj_target.masked_scatter(pos, iou.detach().clamp(min=0.0))
    obj_loss = F.binary_cross_entropy_with_logits(raw[..., 0], obj_target, reduction="sum") / n_pos
    total = obj_loss + BOX_LOSS_WEIGHT * box_loss
    return total, {"loss": total.item(), "obj": obj_loss.item(), "box": box_loss.item()}
