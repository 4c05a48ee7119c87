"""The k-model subsampling ensemble: disjoint subsets, k different members, fused detections with a spread."""

import json

import numpy as np

from companion.perception import EnsembleDetector, load_detector
from groundstation.dataset.synth import generate_dataset, generate_tile
from groundstation.perception.ensemble_cli import main, subset_indices


def test_subsets_are_disjoint_cover_everything_and_are_seeded():
    parts = subset_indices(23, 5, seed=3)
    assert [len(p) for p in parts] == [5, 5, 5, 4, 4]
    assert sorted(np.concatenate(parts).tolist()) == list(range(23))
    again = subset_indices(23, 5, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip(parts, again, strict=True))


def test_ensemble_command_trains_members_on_k_minus_one_subsets(tmp_path):
    generate_dataset(tmp_path / "ds", 14, seed=8, progress=False)
    report_path = tmp_path / "ens.json"
    rc = main(
        [
            "--data",
            str(tmp_path / "ds"),
            "--k",
            "3",
            "--out",
            str(tmp_path / "ens"),
            "--epochs",
            "1",
            "--input-size",
            "64",
            "--report",
            str(report_path),
            "--no-progress",
        ]
    )
    assert rc == 0
    report = json.loads(report_path.read_text())
    members = report["members"]
    assert len(members) == 3 and len({m["weights_sha256"] for m in members}) == 3
    member_reports = [
        json.loads((tmp_path / "ens" / f"member_{j}.report.json").read_text()) for j in range(3)
    ]
    assert all(r["n_train"] in (7, 8) and r["n_val"] == 3 for r in member_reports)  # 2 of 3 subsets of 11
    ens = load_detector(tmp_path / "ens", {"conf_threshold": 0.0})
    assert isinstance(ens, EnsembleDetector) and len(ens.members) == 3
    dets = ens.detect(generate_tile(8, 0)[0])
    assert dets and all(d.box_std_px is not None and d.box_std_px >= 0.0 for d in dets)
