"""The detector scored on SITL camera frames per condition and altitude band, against the truth boxes.

Poses and noise are seeded, so the figures are fixed for a given model: the shipped day-trained model
must find the pad in some daytime frames and do no better at night (the domain gap of the paper).
"""

import json

from groundstation.perception.evaluate_cli import main


def test_evaluate_on_sitl_frames_per_condition_and_band(tmp_path):
    report = tmp_path / "sitl.json"
    argv = ["--model", "models/helipad.pt", "--sitl", "day,night", "--sitl-frames-per-band", "6"]
    assert main([*argv, "--report", str(report)]) == 0
    sitl = json.loads(report.read_text())["sitl_frames"]
    assert set(sitl) == {"day", "night"}
    for cond in ("day", "night"):
        assert set(sitl[cond]) == {"5-20m", "20-60m", "60-120m", "all"}
        assert sitl[cond]["all"]["frames_in_view"] > 0
        for band in sitl[cond].values():
            if band["frames_in_view"]:
                assert 0.0 <= band["recall"] <= 1.0
                assert 0.0 <= band["mean_confidence"] <= 1.0
    assert sitl["day"]["all"]["recall"] > 0.0
    assert sitl["night"]["all"]["recall"] <= sitl["day"]["all"]["recall"]
    assert sitl["night"]["all"]["mean_confidence"] <= sitl["day"]["all"]["mean_confidence"]
