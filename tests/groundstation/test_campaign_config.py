"""The campaign config and the child configs the ground station derives from the processes' own."""

from pathlib import Path

import pytest

from companion.config import load_companion_config
from groundstation.campaign.config import REPO_ROOT, load_campaign_config
from groundstation.campaign.pair import derived_config
from msgs.config import ConfigError
from sitl.app.config import load_sitl_config


def test_shipped_campaign_config_is_the_paper_setup():
    cfg = load_campaign_config()
    assert (cfg.start.half_range_xy_m, cfg.start.height_min_m, cfg.start.height_max_m) == (40.0, 20.0, 120.0)
    assert (cfg.scoring.success_radius_xy_m, cfg.scoring.success_tol_z_m) == (4.0, 1.0)
    assert cfg.trial.timeout_sim_s == 150.0 and cfg.trials == 10 and cfg.clock.value == "lockstep"
    assert cfg.probe.start_ned_m == (40.0, 40.0, -120.0)


def test_lockstep_overrides_are_valid_fields_of_the_children(tmp_path):
    pc = load_campaign_config().processes
    comp = derived_config(
        None, REPO_ROOT / "configs" / "companion.yaml", pc.lockstep_companion_overrides, tmp_path / "c.yaml"
    )
    sitl = derived_config(
        None, REPO_ROOT / "configs" / "sitl.yaml", pc.lockstep_sitl_overrides, tmp_path / "s.yaml"
    )
    c = load_companion_config(Path(comp))
    assert c.camera.stale_after_s == pc.lockstep_companion_overrides["camera.stale_after_s"]
    assert c.link.pose_wait_s == pc.lockstep_companion_overrides["link.pose_wait_s"]
    s = load_sitl_config(sitl)
    assert s.clock.ack_timeout_s == pc.lockstep_sitl_overrides["clock.ack_timeout_s"]
    # everything else is the child's own config, untouched
    base = load_companion_config(REPO_ROOT / "configs" / "companion.yaml")
    assert c.tracker == base.tracker and c.control == base.control
    assert (
        derived_config("given.yaml", REPO_ROOT / "configs" / "sitl.yaml", {}, tmp_path / "n.yaml")
        == "given.yaml"
    )


def test_override_into_a_scalar_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="not a section"):
        derived_config(
            None, REPO_ROOT / "configs" / "companion.yaml", {"camera.source.x": 1}, tmp_path / "c.yaml"
        )


def test_each_companion_process_of_a_pair_gets_its_own_stats_file(tmp_path):
    """A pair that restarts its companion (a fresh one for the probe, or after a lost trial) must not let
    the new process overwrite the stage clocks of the one that flew the trials (benchmarks/campaign.py)."""
    from groundstation.campaign.pair import Pair

    pair = Pair(load_campaign_config(), 0, tmp_path, "models/helipad.pt")
    names = []
    for _ in range(3):
        pair.companion_starts += 1  # as launch_companion counts each start
        names.append(pair._companion_stats_name())
    assert names == ["companion_stats", "companion2_stats", "companion3_stats"]
