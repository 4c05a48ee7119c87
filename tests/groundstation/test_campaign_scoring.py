"""Pure campaign pieces: start generation, scoring edges, Wilson interval, end-of-trial rules, report."""

import json
import math

import numpy as np
import pytest
from scipy import stats

from groundstation.campaign.config import CampaignConfig, ScoringConfig, StartConfig, load_campaign_config
from groundstation.campaign.monitor import CSV_HEADER, Outcome, TrialMonitor
from groundstation.campaign.plots import plot_campaign, read_truth_csv
from groundstation.campaign.report import TrialResult, build_report, write_report
from groundstation.campaign.scoring import final_error, is_success, tilt_deg, wilson_interval
from groundstation.campaign.starts import trial_start, trial_starts
from msgs import SimTruth
from msgs.config import ConfigError

PAD = (0.0, 0.0, 0.0)


def test_starts_are_uniform_in_the_paper_box():
    cfg = StartConfig()
    s = trial_starts(7, 3000, cfg)
    ned = np.array([t.start_ned_m for t in s])
    assert np.all(np.abs(ned[:, :2]) <= 40.0)
    assert np.all((-ned[:, 2] >= 20.0) & (-ned[:, 2] <= 120.0))
    # Kolmogorov-Smirnov against the uniform distributions the paper states
    assert stats.kstest(ned[:, 0], stats.uniform(-40, 80).cdf).pvalue > 1e-3
    assert stats.kstest(ned[:, 1], stats.uniform(-40, 80).cdf).pvalue > 1e-3
    assert stats.kstest(-ned[:, 2], stats.uniform(20, 100).cdf).pvalue > 1e-3
    assert abs(np.corrcoef(ned[:, 0], ned[:, 1])[0, 1]) < 0.1
    assert len({t.sim_seed for t in s}) == len(s)


def test_starts_come_from_the_seed_alone():
    cfg = StartConfig()
    a, b = trial_starts(3, 10, cfg), trial_starts(3, 10, cfg)
    assert a == b
    assert trial_starts(3, 4, cfg) == a[:4]  # a shorter campaign is a prefix of a longer one
    assert trial_start(3, 6, cfg) == a[6]
    assert trial_starts(4, 10, cfg) != a
    narrow = trial_starts(3, 50, StartConfig(half_range_xy_m=2.0, height_min_m=10.0, height_max_m=12.0))
    assert all(abs(t.start_ned_m[0]) <= 2.0 and -12.0 <= t.start_ned_m[2] <= -10.0 for t in narrow)


def test_start_config_rejects_bad_ranges():
    with pytest.raises(ConfigError, match="height_max_m"):
        load_campaign_config(None, {"start.height_min_m": 50.0, "start.height_max_m": 30.0})
    with pytest.raises(ConfigError, match="half_range_xy_m"):
        load_campaign_config(None, {"start.half_range_xy_m": -1.0})
    with pytest.raises(ConfigError, match="unknown key"):
        load_campaign_config(None, {"start.radius": 3.0})


def test_scoring_edges_exactly_4_m_and_1_m():
    cfg = ScoringConfig()
    on_edge = final_error((4.0, 0.0, -1.0), PAD, cfg)
    assert on_edge.xy_m == 4.0 and on_edge.z_m == 1.0
    assert is_success(on_edge, cfg)
    assert is_success(final_error((0.0, -4.0, 1.0), PAD, cfg), cfg)  # 1 m below the pad counts too
    assert not is_success(final_error((4.0 + 1e-9, 0.0, 0.0), PAD, cfg), cfg)
    assert not is_success(final_error((0.0, 0.0, -1.0 - 1e-9), PAD, cfg), cfg)
    # 3-4-5: 5 m away diagonally fails although each axis is within 4 m
    assert not is_success(final_error((3.0, 4.0, 0.0), PAD, cfg), cfg)
    # the rest height of the gear is taken out: standing on the pad is zero vertical error
    rest = ScoringConfig(rest_height_m=2.5)
    assert final_error((0.0, 0.0, -2.5), PAD, rest).z_m == 0.0
    assert final_error((1.0, 1.0, -12.5), (1.0, 1.0, -10.0), rest).z_m == 0.0


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(0, 10)[1] == pytest.approx(0.2775, abs=1e-4)
    assert wilson_interval(10, 10)[1] == 1.0 and wilson_interval(10, 10)[0] == pytest.approx(0.7225, abs=1e-4)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(3, 2)


def _truth(t, pos, vel=(0.0, 0.0, 0.0), landed=False, armed=True, quat=(1.0, 0.0, 0.0, 0.0)):
    return SimTruth(
        t_s=t,
        pos_ned_m=pos,
        vel_ned_m_s=vel,
        quat_wxyz=quat,
        landed=landed,
        armed=armed,
        mode="offboard",
        pad_ned_m=PAD,
    )


def _descent(v_down, dt=0.05, h0=5.0, x=1.0):
    """A straight descent at v_down, touchdown, then landed and disarmed 3 s later."""
    out, t, h = [], 10.0, h0
    while h > 0:
        out.append(_truth(t, (x, 0.0, -h), (0.0, 0.0, v_down)))
        t, h = t + dt, h - v_down * dt
    for k in range(60):
        out.append(_truth(t + k * dt, (x, 0.0, 0.0), landed=k >= 20, armed=k < 40))
    return out


def test_monitor_landing_touchdown_speed_and_duration():
    mon = TrialMonitor(ScoringConfig(), timeout_sim_s=150.0)
    outcome = None
    for s in _descent(0.8):
        outcome = mon.update(s)
        if outcome:
            break
    assert outcome is Outcome.LANDED
    assert mon.touchdown_speed_m_s == pytest.approx(0.8)
    assert mon.duration_s == pytest.approx(mon.last.t_s - 10.0)
    assert not mon.last.armed and mon.last.landed


def test_monitor_hard_touchdown_is_a_crash():
    mon = TrialMonitor(ScoringConfig(crash_speed_m_s=3.0), timeout_sim_s=150.0)
    outcomes = [mon.update(s) for s in _descent(4.0)]
    assert Outcome.CRASHED in outcomes and "touchdown" in mon.reason


def test_monitor_tilt_is_a_crash_and_timeout_is_exact():
    mon = TrialMonitor(ScoringConfig(crash_tilt_deg=60.0), timeout_sim_s=150.0)
    c, s = math.cos(math.radians(35.0)), math.sin(math.radians(35.0))  # 70 deg roll
    assert mon.update(_truth(0.0, (0.0, 0.0, -20.0), quat=(c, s, 0.0, 0.0))) is Outcome.CRASHED
    assert tilt_deg((c, s, 0.0, 0.0)) == pytest.approx(70.0)
    mon = TrialMonitor(ScoringConfig(), timeout_sim_s=150.0)
    assert mon.update(_truth(2.0, (0.0, 0.0, -20.0))) is None
    assert mon.update(_truth(151.99, (0.0, 0.0, -20.0))) is None
    assert mon.update(_truth(152.0, (0.0, 0.0, -20.0))) is Outcome.TIMEOUT


def _result(i, ok, err, csv=None):
    return TrialResult(
        index=i,
        sim_seed=i,
        start_ned_m=(1.0, 2.0, -30.0),
        yaw_deg=0.0,
        outcome="landed" if ok else "timeout",
        success=ok,
        reason=None if ok else "slow",
        final_pos_ned_m=(err, 0.0, 0.0),
        final_error_xy_m=err,
        final_error_z_m=0.0,
        touchdown_speed_m_s=0.5,
        max_tilt_deg=3.0,
        duration_s=40.0,
        wall_time_s=5.0,
        worker=0,
        truth_csv=csv,
        tlog=None,
    )


def test_report_schema_stats_and_plots(tmp_path):
    mon = TrialMonitor(ScoringConfig(), timeout_sim_s=150.0)
    for s in _descent(0.8):
        if mon.update(s):
            break
    (tmp_path / "t0.csv").write_text("\n".join([CSV_HEADER, *mon.rows]) + "\n")
    tr = read_truth_csv(tmp_path / "t0.csv")
    assert tr["pos_n_m"][0] == 1.0 and tr["t_trial_s"].size == len(mon.rows) and tr["t_trial_s"][0] == 0.0
    cfg = CampaignConfig(trials=3)
    results = [_result(2, False, 6.0), _result(0, True, 1.0, "t0.csv")]  # out of order on purpose
    rep = build_report(cfg, results, wall_time_s=16.0, complete=False, model_sha256="ab")
    assert [r["index"] for r in rep["trials"]] == [0, 2]
    assert rep["unfinished_trials"] == [1] and not rep["complete"]
    assert rep["success_rate"] == 0.5 and rep["ci95"] == list(wilson_interval(1, 2))
    assert rep["final_error_xy_m"] == {"mean": 3.5, "std": 2.5, "n": 2}
    assert rep["sim_time_s"] == 80.0 and rep["speedup"] == 5.0
    rep["plots"] = plot_campaign(rep, tmp_path)
    for rel in rep["plots"].values():
        assert (tmp_path / rel).stat().st_size > 10_000
    write_report(tmp_path / "r.json", rep)
    back = json.loads((tmp_path / "r.json").read_text())
    assert back == json.loads(json.dumps(rep))
    assert not list(tmp_path.glob(".r.json.tmp*"))


def test_resume_is_refused_after_a_flight_config_changes_and_records_the_code(tmp_path):
    from groundstation.campaign.report import ResumeError, flight_configs_sha256, load_resumable

    companion_yaml = tmp_path / "companion.yaml"
    companion_yaml.write_text("detector:\n  min_confidence: 0.25\n")
    cfg = CampaignConfig.model_validate({"trials": 2, "processes": {"companion_config": str(companion_yaml)}})
    versions = [{"git_commit": "c0ffee", "git_dirty": False, "trials_before": 0}]
    prov = {"flight_configs_sha256": flight_configs_sha256(cfg), "code_versions": versions}
    rep = build_report(cfg, [_result(0, True, 1.0)], wall_time_s=5.0, complete=False, model_sha256="ab",
                       provenance=prov)  # fmt: skip
    write_report(tmp_path / "r.json", rep)
    back = load_resumable(tmp_path / "r.json", cfg)
    assert sorted(back.results) == [0] and back.code_versions == versions

    companion_yaml.write_text("# a comment does not count\ndetector: {min_confidence: 0.25}\n")
    assert load_resumable(tmp_path / "r.json", cfg) is not None  # same parsed content
    companion_yaml.write_text("detector:\n  min_confidence: 0.3\n")
    with pytest.raises(ResumeError, match="other SITL or companion configs"):
        load_resumable(tmp_path / "r.json", cfg)

    old = {k: v for k, v in rep.items() if k not in prov}  # a report from before the fingerprint
    write_report(tmp_path / "old.json", old)
    assert load_resumable(tmp_path / "old.json", cfg).code_versions == []
