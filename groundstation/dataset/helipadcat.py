"""HelipadCat importer: the published CSV plus its folder of 640x640 images -> a YOLO dataset.

CSV columns: Helipad_number, FAA_index, latitude, longitude, zoom, groundtruth, category, minX, minY,
maxX, maxY, url. One row per box; several rows with one Helipad_number are several boxes of one
image; a box of -1 means "no box", so an image with no valid box is a negative (empty label file).
Images are found by name ``Helipad_{number:05d}.{png,jpg}`` anywhere under the image folder (the
original tool stores them in ``Folder_{number // 100:03d}/``). Unusable rows (missing or non-numeric
fields, inverted or out-of-image boxes, missing image files) are skipped and listed in the report.
Boxes that overrun the image edge by a few pixels are clipped to it.
"""

from __future__ import annotations

import csv
import logging
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from groundstation.dataset import yolo

log = logging.getLogger(__name__)

REQUIRED_COLUMNS = ("Helipad_number", "zoom", "groundtruth", "category", "minX", "minY", "maxX", "maxY")
EDGE_TOLERANCE_PX = 4.0


@dataclass
class HelipadImage:
    number: int
    category: str
    zoom: int
    groundtruth: bool
    boxes: list[tuple[float, float, float, float]] = field(default_factory=list)


def _parse_bool(text: str) -> bool:
    t = text.strip().lower()
    if t in ("true", "1", "yes"):
        return True
    if t in ("false", "0", "no"):
        return False
    raise ValueError(f"groundtruth {text!r} is not a boolean")


def read_csv(csv_path: str | Path) -> tuple[dict[int, HelipadImage], list[dict]]:
    """Group rows by helipad; returns images by number and the unusable rows ``{row, reason}``."""
    path = Path(csv_path)
    bad: list[dict] = []
    images: dict[int, HelipadImage] = {}
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in REQUIRED_COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: missing columns {missing} (have {reader.fieldnames})")
        for row_no, row in enumerate(reader, start=2):  # row 1 is the header
            try:
                number = int(float(row["Helipad_number"]))
                box = tuple(float(row[k]) for k in ("minX", "minY", "maxX", "maxY"))
                img = images.setdefault(
                    number,
                    HelipadImage(
                        number,
                        row["category"].strip() or "unknown",
                        int(float(row["zoom"])),
                        _parse_bool(row["groundtruth"]),
                    ),
                )
            except (TypeError, ValueError) as exc:
                bad.append({"row": row_no, "reason": f"unparseable field: {exc}"})
                continue
            if all(v == -1 for v in box):
                continue  # "no box": the image stays a negative unless another row has one
            x0, y0, x1, y1 = box
            if not (x1 > x0 and y1 > y0):
                bad.append({"row": row_no, "reason": f"inverted or empty box {box}"})
                continue
            img.boxes.append(box)
    return images, bad


def _find_images(image_dir: Path) -> dict[int, Path]:
    found: dict[int, Path] = {}
    for p in sorted(image_dir.rglob("Helipad_*")):
        if p.suffix.lower() in yolo.IMAGE_SUFFIXES:
            try:
                found.setdefault(int(p.stem.split("_", 1)[1]), p)
            except ValueError:
                continue
    return found


def import_helipadcat(
    csv_path: str | Path, image_dir: str | Path, out: str | Path, seed: int = 0, val_fraction: float = 0.2
) -> dict:
    """Write the YOLO dataset; returns a report with counts, categories and every unusable row."""
    images, bad = read_csv(csv_path)
    files = _find_images(Path(image_dir))
    root = Path(out)
    yolo.prepare_dirs(root)
    usable: list[tuple[HelipadImage, Path, np.ndarray, int, int]] = []
    for number in sorted(images):
        rec = images[number]
        src = files.get(number)
        if src is None:
            bad.append({"helipad": number, "reason": "image file not found"})
            continue
        im = cv2.imread(str(src), cv2.IMREAD_COLOR)
        if im is None:
            bad.append({"helipad": number, "reason": f"unreadable image {src.name}"})
            continue
        h, w = im.shape[:2]
        boxes = np.array(rec.boxes, dtype=np.float64).reshape(-1, 4)
        over = (
            (boxes[:, :2] < -EDGE_TOLERANCE_PX).any(1)
            | (boxes[:, 2] > w + EDGE_TOLERANCE_PX)
            | (boxes[:, 3] > h + EDGE_TOLERANCE_PX)
        )
        for b in boxes[over]:
            bad.append({"helipad": number, "reason": f"box {tuple(b)} outside the {w}x{h} image"})
        boxes = boxes[~over]
        boxes[:, 0::2] = boxes[:, 0::2].clip(0, w)
        boxes[:, 1::2] = boxes[:, 1::2].clip(0, h)
        usable.append((rec, src, boxes, w, h))
    train_idx, val_idx = yolo.split_indices(len(usable), seed, val_fraction)
    split_of = {int(i): "train" for i in train_idx} | {int(i): "val" for i in val_idx}
    meta_images = {}
    for i, (rec, src, boxes, w, h) in enumerate(usable):
        split, name = split_of[i], f"Helipad_{rec.number:05d}"
        shutil.copyfile(src, root / "images" / split / f"{name}{src.suffix.lower()}")
        (root / "labels" / split / f"{name}.txt").write_text(yolo.format_label(boxes, w, h))
        meta_images[name] = {
            "split": split,
            "category": rec.category,
            "zoom": rec.zoom,
            "groundtruth": rec.groundtruth,
            "n_boxes": len(boxes),
        }
    yolo.write_data_yaml(root)
    n_pos = sum(1 for v in meta_images.values() if v["n_boxes"])
    report = {
        "source": "helipadcat",
        "csv": str(csv_path),
        "seed": seed,
        "n_images": len(usable),
        "n_train": len(train_idx),
        "n_val": len(val_idx),
        "n_positive": n_pos,
        "n_negative": len(usable) - n_pos,
        "n_boxes": int(sum(v["n_boxes"] for v in meta_images.values())),
        "categories": sorted({v["category"] for v in meta_images.values()}),
        "unusable": bad,
    }
    yolo.write_meta(root, {**report, "images": meta_images})
    if bad:
        log.warning("helipadcat: %d unusable rows/images (listed in the report)", len(bad))
    return report
