"""Synthetic HelipadCat-like dataset: seeded 640x640 daytime satellite tiles, with and without pads.

Tile ``i`` of seed ``s`` depends only on ``(s, i)`` (its own RNG), so any subset regenerates
bit-identically and tiles can be drawn in any order. 80/20 train/val split by the seed
(:func:`groundstation.dataset.yolo.split_indices`). The look (fields, roofs, painted pads in daylight)
is deliberately unlike the SITL camera's night-capable vertiport world.
"""

from __future__ import annotations

import logging
from enum import StrEnum
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from groundstation.dataset import yolo
from groundstation.dataset.synth_pads import PAD_SIZE_RANGE_PX, PadCategory, composite_pad
from groundstation.dataset.synth_scene import TILE_PX, draw_background, draw_background_at, finish_tile

log = logging.getLogger(__name__)


class View(StrEnum):
    """How the tiles look down: HelipadCat's satellite zoom, or a 90-degree camera 15-130 m up."""

    SATELLITE = "satellite"
    APPROACH = "approach"


GENERATOR_VERSIONS = {View.SATELLITE: "synth/1", View.APPROACH: "synth/2-approach"}
GENERATOR_VERSION = GENERATOR_VERSIONS[View.SATELLITE]
NEGATIVE_FRACTION = 0.2
SECOND_PAD_PROB = 0.08
CATEGORIES = tuple(PadCategory)
NATIVE_GSD_M = 0.15  # m/px of the native drawing (HelipadCat's zoom 20)
APPROACH_HEIGHT_M = (15.0, 130.0)  # the approach view's heights, uniform: a 90-degree lens sees 2h across
MAX_PAD_FRACTION = 0.62  # a pad's side at most this share of the tile (so that it fits with its margin)


def approach_zoom(rng: np.random.Generator) -> float:
    """Ground sample distance over the native one for a 640-px, 90-degree view from a uniform height."""
    height_m = rng.uniform(*APPROACH_HEIGHT_M)
    return 2.0 * height_m / TILE_PX / NATIVE_GSD_M


def generate_tile(
    seed: int, index: int, view: View | str = View.SATELLITE
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Tile image (640,640,3) BGR, boxes (N,4) px corners, category names; N = 0 for a negative.

    ``view="approach"``: the same scene drawn at the ground sample distance a 90-degree camera has at a
    height uniform in 15-130 m (0.05-0.41 m/px), pads with it (a 20 m pad from 120 m: 53 px of 640),
    with more varied markings (``synth_pads.draw_pad(variety=True)``).
    """
    view = View(view)
    rng = np.random.default_rng([seed, index, 0x7E1E] if view == View.SATELLITE else [seed, index, 0x7E1E, 2])
    zoom = approach_zoom(rng) if view == View.APPROACH else 1.0
    img = draw_background(rng) if view == View.SATELLITE else draw_background_at(rng, zoom)
    boxes, cats = [], []
    n_pads = 0 if rng.random() < NEGATIVE_FRACTION else (2 if rng.random() < SECOND_PAD_PROB else 1)
    for _ in range(n_pads):
        size = float(np.exp(rng.uniform(*np.log(PAD_SIZE_RANGE_PX))))
        if view == View.APPROACH:
            size = min(size / zoom, MAX_PAD_FRACTION * TILE_PX)
        half = size * 0.75
        for _attempt in range(10):
            centre = rng.uniform(half, TILE_PX - half, 2)
            if all(
                abs(centre[0] - (b[0] + b[2]) / 2) > half + (b[2] - b[0]) / 2
                or abs(centre[1] - (b[1] + b[3]) / 2) > half + (b[3] - b[1]) / 2
                for b in boxes
            ):
                break
        else:
            continue
        cat = CATEGORIES[int(rng.integers(len(CATEGORIES)))]
        box = composite_pad(
            img,
            cat,
            size,
            (float(centre[0]), float(centre[1])),
            float(rng.uniform(0, 360)),
            rng,
            variety=view == View.APPROACH,
        )
        if box is not None:
            boxes.append(box)
            cats.append(cat.value)
    if boxes and rng.random() < 0.1:  # a tree crown overhanging a pad edge
        b = boxes[0]
        edge = (int(b[0] + (b[2] - b[0]) * rng.uniform(-0.1, 1.1)), int(b[1] if rng.random() < 0.5 else b[3]))
        cv2.circle(img, edge, int((b[2] - b[0]) * rng.uniform(0.1, 0.2)), (40, 85, 45), -1, cv2.LINE_AA)
    return finish_tile(img, rng), np.array(boxes, dtype=np.float64).reshape(-1, 4), cats


def generate_dataset(
    out: str | Path,
    n: int,
    seed: int,
    val_fraction: float = 0.2,
    jpeg_quality: int = 90,
    progress: bool = True,
    view: View | str = View.SATELLITE,
) -> dict:
    """Write ``n`` tiles as a YOLO dataset under ``out``; returns the summary also saved in meta.json."""
    if n < 2:
        raise ValueError(f"n must be >= 2 (one train and one val tile), got {n}")
    if not 1 <= jpeg_quality <= 100:
        raise ValueError(f"jpeg_quality must be in [1, 100], got {jpeg_quality}")
    root = Path(out)
    yolo.prepare_dirs(root)
    train_idx, val_idx = yolo.split_indices(n, seed, val_fraction)
    split_of = {int(i): "train" for i in train_idx} | {int(i): "val" for i in val_idx}
    images: dict[str, dict] = {}
    for i in tqdm(range(n), desc="synth tiles", disable=not progress, unit="tile"):
        img, boxes, cats = generate_tile(seed, i, view)
        name, split = f"synth_{seed}_{i:05d}", split_of[i]
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        if not ok:
            raise RuntimeError(f"JPEG encoding failed for tile {i}")
        (root / "images" / split / f"{name}.jpg").write_bytes(buf.tobytes())
        (root / "labels" / split / f"{name}.txt").write_text(yolo.format_label(boxes, TILE_PX, TILE_PX))
        images[name] = {"split": split, "categories": cats}
    yolo.write_data_yaml(root)
    n_pos = sum(1 for v in images.values() if v["categories"])
    meta = {
        "source": "synthetic",
        "generator": GENERATOR_VERSIONS[View(view)],
        "view": str(View(view)),
        "seed": seed,
        "n": n,
        "n_train": len(train_idx),
        "n_val": len(val_idx),
        "n_positive": n_pos,
        "n_negative": n - n_pos,
        "categories": [c.value for c in CATEGORIES],
        "images": images,
    }
    yolo.write_meta(root, meta)
    log.info("wrote %d synthetic tiles (%d with pads) to %s", n, n_pos, root)
    return {k: v for k, v in meta.items() if k != "images"}
