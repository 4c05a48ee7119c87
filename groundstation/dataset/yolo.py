"""The YOLO dataset layout every tool here reads and writes.

    DIR/images/{train,val}/NAME.jpg|png   DIR/labels/{train,val}/NAME.txt   DIR/data.yaml   DIR/meta.json

A label line is ``class xc yc w h`` normalised to the image size; an empty label file is a negative
(no helipad). ``data.yaml`` follows the Ultralytics layout (``path``, ``train``, ``val``, ``nc``,
``names``) so the same folder also trains a stock YOLO. Coordinates are written with 12 significant
digits, so pixel corners survive corner -> YOLO -> corner to well below 1e-6 px.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import yaml

SPLITS = ("train", "val")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
CLASS_NAMES = ("helipad",)


def corners_to_yolo(boxes_xyxy_px: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
    """(N,4) pixel corners -> (N,4) normalised (xc, yc, w, h)."""
    b = np.asarray(boxes_xyxy_px, dtype=np.float64).reshape(-1, 4)
    size = np.array([width_px, height_px], dtype=np.float64)
    return np.concatenate([(b[:, :2] + b[:, 2:]) / 2.0 / size, (b[:, 2:] - b[:, :2]) / size], axis=1)


def yolo_to_corners(boxes_cxcywh: np.ndarray, width_px: int, height_px: int) -> np.ndarray:
    """(N,4) normalised (xc, yc, w, h) -> (N,4) pixel corners."""
    b = np.asarray(boxes_cxcywh, dtype=np.float64).reshape(-1, 4)
    size = np.array([width_px, height_px], dtype=np.float64)
    c, wh = b[:, :2] * size, b[:, 2:] * size
    return np.concatenate([c - wh / 2.0, c + wh / 2.0], axis=1)


def format_label(boxes_xyxy_px: np.ndarray, width_px: int, height_px: int, class_id: int = 0) -> str:
    rows = corners_to_yolo(boxes_xyxy_px, width_px, height_px)
    return "".join(f"{class_id} " + " ".join(f"{v:.12g}" for v in r) + "\n" for r in rows)


def parse_label(text: str, width_px: int, height_px: int, source: str = "label") -> np.ndarray:
    """YOLO label text -> (N,4) pixel corners; a malformed line raises naming ``source`` and the line."""
    rows = []
    for n, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 5:
            raise ValueError(f"{source}:{n}: expected 'class xc yc w h', got {line!r}")
        try:
            vals = [float(p) for p in parts[1:]]
        except ValueError:
            raise ValueError(f"{source}:{n}: non-numeric value in {line!r}") from None
        if any(v < 0 or v > 1 for v in vals):
            raise ValueError(f"{source}:{n}: normalised values must lie in [0, 1], got {line!r}")
        rows.append(vals)
    return yolo_to_corners(np.array(rows).reshape(-1, 4), width_px, height_px)


def split_indices(n: int, seed: int, val_fraction: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Disjoint sorted (train, val) index arrays; the same ``seed`` and ``n`` always give the same split."""
    if not 0.0 < val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in (0, 1), got {val_fraction}")
    perm = np.random.default_rng([seed, 0x5917]).permutation(n)
    n_val = int(round(n * val_fraction))
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


def prepare_dirs(root: Path) -> None:
    for kind in ("images", "labels"):
        for split in SPLITS:
            (root / kind / split).mkdir(parents=True, exist_ok=True)


def write_data_yaml(root: Path) -> None:
    data = {
        "path": str(root.resolve()),
        "train": "images/train",
        "val": "images/val",
        "nc": len(CLASS_NAMES),
        "names": list(CLASS_NAMES),
    }
    (root / "data.yaml").write_text(yaml.safe_dump(data, sort_keys=False))


def write_meta(root: Path, meta: dict) -> None:
    (root / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True))


def list_split(root: str | Path, split: str) -> list[tuple[Path, Path]]:
    """Sorted (image, label) pairs of one split; a missing label file is an error, not a negative."""
    root = Path(root)
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    img_dir = root / "images" / split
    if not img_dir.is_dir():
        raise FileNotFoundError(f"{root}: not a YOLO dataset (no images/{split}/ folder)")
    pairs = []
    for img in sorted(p for p in img_dir.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
        lbl = root / "labels" / split / (img.stem + ".txt")
        if not lbl.is_file():
            raise FileNotFoundError(f"{img}: no label file {lbl} (negatives need an empty one)")
        pairs.append((img, lbl))
    return pairs
