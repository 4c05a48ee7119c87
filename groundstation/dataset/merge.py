"""Merge YOLO helipad datasets into one (``python -m groundstation dataset merge``).

Each source keeps its own train/val split; its files are linked (or copied across file systems) under
a per-source prefix, so that two synthetic sets with the same tile names (``synth_0_00000``) stay apart
and a model can learn from satellite-zoom and approach-view tiles, or synthetic tiles and HelipadCat,
at once. ``meta.json`` names every source with its own ``meta.json`` (generator, tile count, seed).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from groundstation.dataset import yolo
from msgs.cli import UsageError


def _link(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:  # another file system, or links not allowed
        shutil.copy2(src, dst)


def merge_datasets(sources: list[str | Path], out: str | Path) -> dict:
    """Merge ``sources`` (YOLO dataset folders) into a new folder ``out``; returns the summary."""
    out = Path(out)
    srcs = [Path(s) for s in sources]
    allowed = "two or more different dataset folders"
    if len(srcs) < 2:
        raise UsageError("sources", [str(s) for s in srcs], allowed)
    if len({s.resolve() for s in srcs}) != len(srcs):
        raise UsageError("sources", [str(s) for s in srcs], allowed, "a source is given twice")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UsageError("--out", str(out), "a new or empty folder")
    listed = [{split: yolo.list_split(s, split) for split in yolo.SPLITS} for s in srcs]  # checks each source
    counts = {split: 0 for split in yolo.SPLITS}
    meta_sources = []
    for k, (src, splits) in enumerate(zip(srcs, listed, strict=True)):
        prefix = f"m{k}_"
        for split, pairs in splits.items():
            (out / "images" / split).mkdir(parents=True, exist_ok=True)
            (out / "labels" / split).mkdir(parents=True, exist_ok=True)
            for img, lbl in pairs:
                _link(img, out / "images" / split / (prefix + img.name))
                _link(lbl, out / "labels" / split / (prefix + lbl.name))
            counts[split] += len(pairs)
        meta = src / "meta.json"
        src_meta = json.loads(meta.read_text()) if meta.is_file() else {}
        meta_sources.append(
            {
                "path": str(src),
                "prefix": prefix,
                "generator": src_meta.get("generator"),
                "n": src_meta.get("n"),
                "seed": src_meta.get("seed"),
                **{f"n_{split}": len(pairs) for split, pairs in splits.items()},
            }
        )
    yolo.write_data_yaml(out)
    summary = {"generator": "merge/1", "sources": meta_sources, **{f"n_{s}": n for s, n in counts.items()}}
    yolo.write_meta(out, summary)
    return summary
