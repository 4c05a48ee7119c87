"""Dataset splits loaded once into memory at the network's input size, with an on-disk cache.

Decoding and resizing 640-px JPEGs dominates a CPU epoch, so each split is decoded once, resized to
the square input (INTER_AREA) and cached as ``DIR/.cache/{split}_{size}.npz``, keyed by the file list
and sizes. Boxes are kept in the cached image's pixels; ``orig_sizes`` maps them back for evaluation.
"""

from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from groundstation.dataset import yolo

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SplitData:
    """images (N,S,S,3) uint8 BGR; boxes[i] (K,4) px in the S-px image; names; orig_sizes (N,2) as (w, h)."""

    images: np.ndarray
    boxes: list[np.ndarray]
    names: list[str]
    orig_sizes: np.ndarray

    def __len__(self) -> int:
        return len(self.names)

    def subset(self, idx: np.ndarray) -> SplitData:
        idx = np.asarray(idx, dtype=np.int64)
        return SplitData(
            self.images[idx], [self.boxes[i] for i in idx], [self.names[i] for i in idx], self.orig_sizes[idx]
        )


def _cache_key(pairs: list[tuple[Path, Path]], size_px: int) -> str:
    h = hashlib.sha256(str(size_px).encode())
    for img, lbl in pairs:
        st_i, st_l = img.stat(), lbl.stat()
        h.update(f"{img.name}|{st_i.st_size}|{st_i.st_mtime_ns}|{st_l.st_size}|{st_l.st_mtime_ns}".encode())
    return h.hexdigest()[:16]


def load_split(root: str | Path, split: str, size_px: int, use_cache: bool = True) -> SplitData:
    """Decode, resize and label-parse one split (from the cache when it is current)."""
    root = Path(root)
    pairs = yolo.list_split(root, split)
    if not pairs:
        raise ValueError(f"{root}: split '{split}' has no images")
    key = _cache_key(pairs, size_px)
    cache = root / ".cache" / f"{split}_{size_px}.npz"
    if use_cache and cache.is_file():
        with np.load(cache, allow_pickle=False) as z:
            if str(z["key"]) == key:
                offs = z["box_offsets"]
                flat = z["boxes"]
                boxes = [flat[offs[i] : offs[i + 1]] for i in range(len(offs) - 1)]
                return SplitData(z["images"], boxes, [str(n) for n in z["names"]], z["orig_sizes"])
    images = np.empty((len(pairs), size_px, size_px, 3), np.uint8)
    boxes, sizes = [], np.empty((len(pairs), 2), np.int64)
    for i, (img_path, lbl_path) in enumerate(pairs):
        img = cv2.imread(str(img_path), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError(f"{img_path}: not a readable image")
        h, w = img.shape[:2]
        sizes[i] = (w, h)
        images[i] = cv2.resize(img, (size_px, size_px), interpolation=cv2.INTER_AREA)
        b = yolo.parse_label(lbl_path.read_text(), w, h, str(lbl_path))
        boxes.append(b * np.array([size_px / w, size_px / h, size_px / w, size_px / h]))
    data = SplitData(images, boxes, [p[0].name for p in pairs], sizes)
    if use_cache:
        cache.parent.mkdir(exist_ok=True)
        offs = np.cumsum([0] + [len(b) for b in boxes])
        flat = np.concatenate(boxes).reshape(-1, 4) if boxes else np.zeros((0, 4))
        tmp = cache.with_name(f"{cache.stem}.{os.getpid()}.tmp.npz")  # two jobs may load one split at once
        np.savez(
            tmp,
            key=np.array(key),
            images=images,
            boxes=flat,
            box_offsets=offs,
            names=np.array(data.names),
            orig_sizes=sizes,
        )
        tmp.replace(cache)
    log.info("loaded %s/%s: %d images at %d px", root, split, len(pairs), size_px)
    return data
