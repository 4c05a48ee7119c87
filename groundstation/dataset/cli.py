"""``python -m groundstation dataset synth|helipadcat|merge``: build a YOLO-format helipad dataset."""

from __future__ import annotations

import argparse
import json
import logging

from groundstation.dataset.helipadcat import import_helipadcat
from groundstation.dataset.merge import merge_datasets
from groundstation.dataset.synth import View, generate_dataset


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="groundstation dataset", description=__doc__)
    sub = p.add_subparsers(dest="kind", required=True)
    s = sub.add_parser("synth", help="generate synthetic satellite-like tiles with helipads")
    s.add_argument("--n", type=int, required=True, help="number of 640x640 tiles")
    s.add_argument("--seed", type=int, default=0, help="generator and split seed")
    s.add_argument("--out", required=True, help="output dataset folder")
    s.add_argument("--val-fraction", type=float, default=0.2, help="share of tiles in the val split")
    s.add_argument(
        "--view",
        default=View.SATELLITE.value,
        choices=[v.value for v in View],
        help="satellite: HelipadCat's zoom; approach: a 90-degree camera's GSD at 15-130 m",
    )
    s.add_argument("--no-progress", action="store_true")
    h = sub.add_parser("helipadcat", help="import the HelipadCat CSV and its images")
    h.add_argument("--csv", required=True, help="HelipadCat CSV file")
    h.add_argument("--images", required=True, help="folder holding Helipad_NNNNN.png images (any depth)")
    h.add_argument("--out", required=True, help="output dataset folder")
    h.add_argument("--seed", type=int, default=0, help="split seed")
    h.add_argument("--val-fraction", type=float, default=0.2)
    m = sub.add_parser("merge", help="merge YOLO datasets (each keeps its split) into a new folder")
    m.add_argument("sources", nargs="+", help="dataset folders to merge (two or more)")
    m.add_argument("--out", required=True, help="new output dataset folder")
    for q in (s, h, m):
        q.add_argument("--report", default=None, help="write the summary JSON here")
    return p


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    if args.kind == "synth":
        summary = generate_dataset(
            args.out, args.n, args.seed, args.val_fraction, progress=not args.no_progress, view=args.view
        )
    elif args.kind == "merge":
        summary = merge_datasets(args.sources, args.out)
    else:
        summary = import_helipadcat(args.csv, args.images, args.out, args.seed, args.val_fraction)
    text = json.dumps(summary, indent=1)
    if args.report:
        with open(args.report, "w") as f:
            f.write(text)
    print(text)
    return 0
