"""status / best / plot on a finished two-condition study: contours drawn, robust region found, table right."""

from __future__ import annotations

import json
import math

import cv2
import numpy as np

from bo_service.__main__ import main


def _cli(argv: list[str], capsys) -> tuple[int, str]:
    capsys.readouterr()
    rc = main(argv)
    return rc, capsys.readouterr().out


def test_status_best_and_plots_of_a_robust_study(tmp_path, capsys):
    study = tmp_path / "s"
    rc, _ = _cli([
        "run", "--study", str(study), "--objective", "synthetic", "--conditions", "day,night",
        "--aggregate", "worst", "--iterations", "12", "--trials", "20", "--set", "synthetic.noise=binomial",
        "--set", "stop.success_threshold=1.0", "--set", "analysis.grid_n=25",
    ], capsys)  # fmt: skip
    assert rc == 0
    rc, out = _cli(["status", "--study", str(study), "--json"], capsys)
    st = json.loads(out)
    assert st["observations"] >= 6 and st["conditions"] == ["day", "night"] and st["aggregate"] == "worst"
    best = st["best"]
    assert math.hypot(best["params"]["scale"] - 0.77, best["params"]["brightness"] - 0.66) < 0.2
    assert st["baseline"]["objective"] < best["objective"]
    best_cli = json.loads(_cli(["best", "--study", str(study), "--json"], capsys)[1])
    assert best_cli["index"] == best["index"] and best_cli["params"] == best["params"]

    rc, out = _cli(["plot", "--study", str(study)], capsys)
    assert rc == 0
    assert "| day |" in out and "95% CI" in out
    plots = study / "plots"
    for name in ("contour_day.png", "contour_night.png", "region.png"):
        img = cv2.imread(str(plots / name))
        assert img is not None and img.shape[0] > 200 and float(np.std(img)) > 10.0, name
    summary = json.loads((plots / "summary.json").read_text())
    region = summary["region"]
    assert 0.0 < region["fraction"] < 0.5  # the bump is above 60 % only near its peak
    rb = region["best"]
    assert math.hypot(rb["scale"] - 0.77, rb["brightness"] - 0.66) < 0.2
    assert min(rb["condition_means"].values()) > 0.6
    for row in summary["table"]:
        for side in ("baseline", "best"):
            lo, hi = row[side]["ci95"]
            assert lo <= row[side]["success_rate"] <= hi and row[side]["trials"] == 20
        assert row["best"]["success_rate"] > row["baseline"]["success_rate"]


def test_cli_bad_input_is_a_clear_error(tmp_path, capsys):
    assert main(["run", "--study", str(tmp_path / "s"), "--objective", "synthetic", "--kappa", "-3"]) == 2
    assert "--kappa: got -3" in capsys.readouterr().err and not (tmp_path / "s").exists()
    (tmp_path / "nothing").mkdir()
    assert main(["status", "--study", str(tmp_path / "nothing")]) == 2
    assert "not a study" in capsys.readouterr().err
