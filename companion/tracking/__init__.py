"""SORT multi-object tracking and landing-target selection."""

from companion.tracking.sort import Sort, TargetSelector, Track, iou_matrix

__all__ = ["Sort", "TargetSelector", "Track", "iou_matrix"]
