"""The companion's gates between the detector and SORT, in one place for the runtime and the evaluation.

A frame's detections pass, in order: the pad-size gate (``boxes.size_plausible``: a box whose side on the
ground at the vehicle's height is no 20 m pad is dropped), the pad hint if the companion is given one
(``pad_hint.PadHint``: a box whose centre casts onto the ground too far from the survey is dropped), and
the merge of the boxes of one pad (``boxes.merge_same_pad``). ``companion/app.py`` runs this on every
frame; ``groundstation.perception.sitl_frames.CompanionView`` runs the same function to score what the
tracker is given, so the two cannot drift apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.perception.boxes import merge_same_pad, size_plausible


@dataclass(frozen=True)
class Gated:
    """What passed: (K,4) boxes, (K,) scores, and for each the index of its detection in the input (a
    merged box: its best member's); and how many each gate took away."""

    boxes: np.ndarray
    scores: np.ndarray
    source: np.ndarray
    size_rejected: int
    hint_rejected: int
    merged: int


def gate_detections(
    boxes,
    scores,
    k,
    q_wxyz,
    pos_ned_m,
    height_m: float | None,
    pad_side_m: float,
    size_gate_ratio: float,
    hint=None,
    merge: tuple[float, float] | None = None,
) -> Gated:
    """One frame's detections through the gates. ``k``: the frame's pinhole intrinsics (fx, fy, cx, cy);
    ``q_wxyz``, ``pos_ned_m``, ``height_m``: the vehicle's pose at the frame (None where unknown: that
    gate then passes everything); ``hint``: a ``PadHint`` or None; ``merge``: (IoU, nested share) of
    ``merge_same_pad``, None to leave the boxes unmerged."""
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    s = np.asarray(scores, dtype=np.float64).reshape(-1)
    sized = [size_plausible(tuple(x), height_m, k.fx, pad_side_m, size_gate_ratio) for x in b]
    idx = np.flatnonzero(np.array(sized, dtype=bool))
    size_rejected = len(b) - len(idx)
    hint_rejected = 0
    if hint is not None and len(idx):
        near = np.array([hint.admits(b[i], k, q_wxyz, pos_ned_m, height_m) for i in idx], dtype=bool)
        hint_rejected = int((~near).sum())
        idx = idx[near]
    if merge is None or len(idx) < 2:
        return Gated(b[idx], s[idx], idx, size_rejected, hint_rejected, 0)
    merged_b, merged_s, best = merge_same_pad(b[idx], s[idx], *merge)
    return Gated(merged_b, merged_s, idx[best], size_rejected, hint_rejected, len(idx) - len(best))
