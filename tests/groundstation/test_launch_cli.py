"""The launch/campaign/demo command lines refuse bad input with a message naming what is wrong."""

import subprocess
import sys

from groundstation.__main__ import main as groundstation_main


def launch_main(argv):
    return groundstation_main(["launch", *argv])


def campaign_main(argv):
    return groundstation_main(["campaign", *argv])


def test_missing_model_is_named(tmp_path, capsys):
    missing = str(tmp_path / "nope.pt")
    assert launch_main(["--model", missing, "--out", str(tmp_path)]) == 2
    assert campaign_main(["--model", missing, "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.count(f"--model: got {missing!r} (no such file)") == 2


def test_bad_config_values_name_the_field(tmp_path, capsys):
    assert campaign_main(["--trials", "0", "--out", str(tmp_path)]) == 2
    assert "--trials: got 0" in capsys.readouterr().err
    assert campaign_main(["--set", "scoring.success_radius_xy_m=-2", "--out", str(tmp_path)]) == 2
    assert "scoring.success_radius_xy_m" in capsys.readouterr().err
    assert campaign_main(["--set", "trial.timeout_sim_s", "--out", str(tmp_path)]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
    assert campaign_main(["--workers", "4", "--set", "first_instance=8"]) == 2
    assert "exceeds 10 instances" in capsys.readouterr().err


def test_dispatcher_lists_the_commands():
    out = subprocess.run(
        [sys.executable, "-m", "groundstation", "--help"], capture_output=True, text=True, check=True
    )
    for name in ("launch", "campaign", "demo"):
        assert name in out.stdout
