"""The landing site's surveyed position, when the companion is given one, as a gate on detections.

The companion is not told where the pad is (docs/design.md); the optional hint
``detector.pad_hint_ne_m`` says roughly where it lies in the autopilot's local NED frame, as the landing
site's survey in a mission plan would. A detection counts only if the centre of its box, cast onto flat
ground with the vehicle's attitude, position and height at the frame
(:func:`companion.control.geometry.ground_offset_ned`), lies within the hint's radius of it: another
helipad a street away, or the terminal's roof beside the pad, is not the target, however much it looks
like one. The radius is a gate on a measurement whose error grows with the range, as a tracker's gate
grows with its measurement's covariance: ``pad_hint_radius_m`` at the ground (the pad's half side, since
a box around the part of a pad that is in view is centred off the pad's centre, plus the survey's error
and the local frame's drift) and ``pad_hint_radius_per_m`` more for every metre of height (the cast's
angular error: attitude, the camera's mounting, the height's error, a loose box around the pad and its
apron). A frame without a pose (no attitude, position or height yet) is not gated: the hint narrows what
the detector found, it never blinds the companion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.control.geometry import ground_offset_ned


@dataclass(frozen=True)
class PadHint:
    north_m: float
    east_m: float
    radius_m: float  # at the ground
    radius_per_m: float = 0.0  # added per metre of height

    @classmethod
    def from_config(cls, detector_cfg) -> PadHint | None:
        """The hint of a companion ``DetectorConfig``, or None when it has none."""
        ne = detector_cfg.pad_hint_ne_m
        if ne is None:
            return None
        d = detector_cfg
        return cls(float(ne[0]), float(ne[1]), float(d.pad_hint_radius_m), float(d.pad_hint_radius_per_m))

    def radius_at(self, height_m: float) -> float:
        """How far from the hint a detection seen from ``height_m`` above the pad may lie [m]."""
        return self.radius_m + self.radius_per_m * max(float(height_m), 0.0)

    def distance_m(self, box_xyxy_px, k, q_wxyz, pos_ned_m, height_m) -> float | None:
        """Ground distance (m) from the hint to the point under the box's centre; None without a pose,
        or when the centre's ray does not reach the ground. ``k``: pinhole intrinsics (fx, fy, cx, cy)."""
        if q_wxyz is None or pos_ned_m is None or height_m is None or not height_m > 0:
            return None
        u = 0.5 * (float(box_xyxy_px[0]) + float(box_xyxy_px[2]))
        v = 0.5 * (float(box_xyxy_px[1]) + float(box_xyxy_px[3]))
        off = ground_offset_ned(u, v, k, tuple(float(x) for x in q_wxyz), float(height_m))
        if off is None:
            return None
        pos = np.asarray(pos_ned_m, dtype=float)
        return math.hypot(pos[0] + off[0] - self.north_m, pos[1] + off[1] - self.east_m)

    def admits(self, box_xyxy_px, k, q_wxyz, pos_ned_m, height_m) -> bool:
        """Whether a detection may be the pad: its ground point within the radius at this height, or no pose
        to tell."""
        d = self.distance_m(box_xyxy_px, k, q_wxyz, pos_ned_m, height_m)
        return d is None or d <= self.radius_at(height_m)
