"""Dataset tools: YOLO label round trips, the HelipadCat importer, splits and the synthetic generator."""

import csv
import json

import cv2
import numpy as np
import pytest
import yaml

from groundstation.dataset import yolo
from groundstation.dataset.helipadcat import import_helipadcat
from groundstation.dataset.synth import generate_dataset, generate_tile

CSV_COLUMNS = [
    "Helipad_number",
    "FAA_index",
    "latitude",
    "longitude",
    "zoom",
    "groundtruth",
    "category",
    "minX",
    "minY",
    "maxX",
    "maxY",
    "url",
]


def test_corner_yolo_corner_round_trip_is_exact():
    rng = np.random.default_rng(0)
    x0y0 = rng.integers(0, 500, (50, 2))
    boxes = np.concatenate([x0y0, x0y0 + rng.integers(1, 140, (50, 2))], axis=1).astype(float)
    back = yolo.parse_label(yolo.format_label(boxes, 640, 640), 640, 640)
    np.testing.assert_allclose(back, boxes, atol=1e-6, rtol=0)
    assert np.array_equal(np.rint(back), boxes)
    assert yolo.parse_label(yolo.format_label(np.zeros((0, 4)), 640, 640), 640, 640).shape == (0, 4)
    with pytest.raises(ValueError, match="lbl:1"):
        yolo.parse_label("0 0.5 0.5 0.2\n", 640, 640, "lbl")
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        yolo.parse_label("0 1.5 0.5 0.2 0.2\n", 640, 640, "lbl")


def test_splits_are_disjoint_complete_and_stable_per_seed():
    tr, va = yolo.split_indices(101, seed=7)
    assert len(va) == 20 and len(tr) == 81
    assert not set(tr) & set(va) and set(tr) | set(va) == set(range(101))
    tr2, va2 = yolo.split_indices(101, seed=7)
    assert np.array_equal(tr, tr2) and np.array_equal(va, va2)
    assert not np.array_equal(va, yolo.split_indices(101, seed=8)[1])


def _write_png(path, w=640, h=640):
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.full((h, w, 3), 90, np.uint8))


def test_helipadcat_import_keeps_negatives_and_reports_bad_rows(tmp_path):
    rows = [
        [1, 11, 40.0, -74.0, 20, True, "1", 100, 120, 220, 250, ""],  # two boxes in one image
        [1, 11, 40.0, -74.0, 20, True, "1", 300, 300, 340, 330, ""],
        [2, 12, 41.0, -75.0, 20, False, "unknown", -1, -1, -1, -1, ""],  # negative
        [3, 13, 41.0, -75.0, 20, True, "5", 200, 200, 150, 260, ""],  # inverted box
        [4, 14, 41.0, -75.0, 20, True, "2", "abc", 1, 2, 3, ""],  # unparseable
        [5, 15, 41.0, -75.0, 20, True, "3", 10, 10, 50, 50, ""],  # image missing
        [6, 16, 41.0, -75.0, 20, True, "other", 600, 600, 700, 700, ""],  # outside the image
    ]
    csv_path = tmp_path / "helipadcat.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        w.writerows(rows)
    for n in (1, 2, 3, 4, 6):
        _write_png(tmp_path / "img" / f"Folder_{n // 100:03d}" / f"Helipad_{n:05d}.png")
    report = import_helipadcat(csv_path, tmp_path / "img", tmp_path / "out", seed=0)
    reasons = " ".join(r["reason"] for r in report["unusable"])
    assert (
        "inverted" in reasons and "unparseable" in reasons and "not found" in reasons and "outside" in reasons
    )
    assert report["n_images"] == 4  # 1, 2, 3 (its only box dropped: a negative now), 6 (likewise)
    assert report["n_boxes"] == 2 and report["n_positive"] == 1
    labels = {p.stem: p for p in (tmp_path / "out" / "labels").rglob("*.txt")}
    back = yolo.parse_label(labels["Helipad_00001"].read_text(), 640, 640)
    np.testing.assert_allclose(back, [[100, 120, 220, 250], [300, 300, 340, 330]], atol=1e-6)
    assert labels["Helipad_00002"].read_text() == ""
    meta = json.loads((tmp_path / "out" / "meta.json").read_text())
    assert meta["images"]["Helipad_00001"]["category"] == "1"
    data = yaml.safe_load((tmp_path / "out" / "data.yaml").read_text())
    assert data["nc"] == 1 and data["train"] == "images/train"


def test_helipadcat_rejects_csv_without_box_columns(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("Helipad_number,zoom\n1,20\n")
    with pytest.raises(ValueError, match="missing columns"):
        import_helipadcat(p, tmp_path, tmp_path / "out")


def test_synthetic_tiles_are_seeded_and_boxes_fit_the_pads():
    img_a, boxes_a, cats_a = generate_tile(5, 17)
    img_b, boxes_b, _ = generate_tile(5, 17)
    assert np.array_equal(img_a, img_b) and np.array_equal(boxes_a, boxes_b)
    assert not np.array_equal(img_a, generate_tile(6, 17)[0])
    sides, negatives = [], 0
    for i in range(30):
        img, boxes, cats = generate_tile(1, i)
        assert img.shape == (640, 640, 3) and img.dtype == np.uint8 and len(cats) == len(boxes)
        negatives += len(boxes) == 0
        for b in boxes:
            assert 0 <= b[0] < b[2] <= 640 and 0 <= b[1] < b[3] <= 640
            sides.append(max(b[2] - b[0], b[3] - b[1]))
    assert 1 <= negatives <= 15  # ~20 % negatives
    assert min(sides) >= 50 and max(sides) <= 270  # 55-190 px pads, rotated squares up to x1.41


def test_approach_view_spans_the_pad_sizes_of_20_to_120_m_and_keeps_satellite_tiles():
    from groundstation.dataset.synth import APPROACH_HEIGHT_M, View

    sat = generate_tile(1, 3)
    assert np.array_equal(generate_tile(1, 3, View.SATELLITE)[0], sat[0])
    app = generate_tile(1, 3, "approach")
    assert np.array_equal(app[0], generate_tile(1, 3, "approach")[0])
    assert not np.array_equal(app[0], sat[0])
    sides = []
    for i in range(40):
        img, boxes, _ = generate_tile(2, i, View.APPROACH)
        assert img.shape == (640, 640, 3)
        for b in boxes:
            assert 0 <= b[0] < b[2] <= 640 and 0 <= b[1] < b[3] <= 640
            sides.append(min(b[2] - b[0], b[3] - b[1]))
    # a 20 m pad seen from 120 m through a 90-degree lens is 640 * 20 / 240 = 53 px; from 20 m, 320 px
    assert APPROACH_HEIGHT_M[0] <= 20.0 and APPROACH_HEIGHT_M[1] >= 120.0
    assert min(sides) < 53 and max(sides) > 200


def test_generate_dataset_writes_a_yolo_folder(tmp_path):
    summary = generate_dataset(tmp_path / "ds", 12, seed=2, progress=False)
    assert summary["n_train"] == 10 and summary["n_val"] == 2
    pairs = yolo.list_split(tmp_path / "ds", "train") + yolo.list_split(tmp_path / "ds", "val")
    assert len(pairs) == 12
    n_boxes = sum(len(yolo.parse_label(lbl.read_text(), 640, 640)) for _, lbl in pairs)
    assert n_boxes == sum(len(generate_tile(2, i)[1]) for i in range(12))


def test_merge_keeps_every_sources_split_and_files_apart(tmp_path):
    """dataset merge: two synthetic sets with the same tile names, one satellite and one approach view,
    become one dataset whose splits are the sources' splits, each file under its source's prefix."""
    from groundstation.dataset.cli import main as dataset_main
    from groundstation.dataset.merge import merge_datasets
    from groundstation.perception.data import load_split

    a, b = tmp_path / "sat", tmp_path / "appr"
    generate_dataset(a, 5, seed=0, progress=False)
    generate_dataset(b, 5, seed=0, progress=False, view="approach")
    out = tmp_path / "merged"
    assert dataset_main(["merge", str(a), str(b), "--out", str(out)]) == 0
    meta = json.loads((out / "meta.json").read_text())
    assert [s["generator"] for s in meta["sources"]] == ["synth/1", "synth/2-approach"]
    for split in yolo.SPLITS:
        pairs = yolo.list_split(out, split)
        want = [(k, p) for k, src in enumerate((a, b)) for p in yolo.list_split(src, split)]
        assert len(pairs) == len(want) == meta[f"n_{split}"]
        for (img, lbl), (k, (src_img, src_lbl)) in zip(pairs, want, strict=True):
            assert img.name == f"m{k}_{src_img.name}"
            assert img.read_bytes() == src_img.read_bytes() and lbl.read_text() == src_lbl.read_text()
    assert len(load_split(out, "train", 64, use_cache=False)) == meta["n_train"]
    with pytest.raises(ValueError, match="--out.*a new or empty folder"):
        merge_datasets([a, b], out)
    with pytest.raises(ValueError, match="sources.*two or more"):
        merge_datasets([a], tmp_path / "one")
    with pytest.raises(ValueError, match="twice"):
        merge_datasets([a, a], tmp_path / "twice")
    with pytest.raises(FileNotFoundError, match="not a YOLO dataset"):
        merge_datasets([a, tmp_path / "nothing"], tmp_path / "bad")
