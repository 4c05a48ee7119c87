"""Scoring a landing from an external autopilot's own estimate, against the ground it stood on before
take-off (groundstation/external/scoring.py), through the campaign's trial monitor as a run does.

The estimate drifts (PX4 SIH: local z -1.09 m at rest after one flight where it started near 0), so the
ground reference is the local z at rest before take-off, not 0; where the autopilot streams its
barometer, the height above that ground is the barometer's (PX4 SIH: the estimate put a vehicle standing
on the pad 1.61 m up, its barometer 0.03 m)."""

import pytest

from groundstation.campaign.config import ScoringConfig
from groundstation.campaign.monitor import Outcome, TrialMonitor
from groundstation.external.scoring import in_ground_frame, judge
from msgs import SimTruth

LEVEL = (1.0, 0.0, 0.0, 0.0)


def truth(t, pos, landed, armed, vel=(0.0, 0.0, 0.0)):
    return SimTruth(t, tuple(pos), tuple(vel), LEVEL, landed, armed, "LAND", (0.0, 0.0, 0.0))


def fly(samples, ground_z_m, rest_height_m=0.0, timeout_s=150.0, pad=(0.0, 0.0, 0.0), baro_height_m=None):
    """Feed the samples through the monitor in the ground frame; (outcome, error, success)."""
    scoring = ScoringConfig(rest_height_m=rest_height_m)
    mon = TrialMonitor(scoring, timeout_s)
    outcome = None
    for tr in samples:
        outcome = mon.update(in_ground_frame(tr, ground_z_m + rest_height_m, pad))
        if outcome is not None:
            break
    err, ok, _ = judge(mon.last, outcome is Outcome.LANDED, scoring, baro_height_m, pad[2])
    return outcome, err, ok


def descent(end_pos, landed_at_end=True, t_end=60.0):
    """From 20 m over the end point down to it; landed and disarmed at the end if ``landed_at_end``."""
    n, e, d = end_pos
    out = [truth(t, (n, e, d - 20.0 * (1 - t / t_end)), False, True, (0, 0, 0.33)) for t in range(int(t_end))]
    out.append(truth(t_end, end_pos, landed_at_end, True))
    out.append(truth(t_end + 2.0, end_pos, landed_at_end, not landed_at_end))
    return out


@pytest.mark.parametrize("ground_z", [0.0, -1.09, 0.8])
def test_pad_landing_within_4_m_passes_whatever_the_estimate_drifted(ground_z):
    # PX4 after a flight: at rest on the pad its local z reads ground_z; it lands back there 3.5 m off
    outcome, err, ok = fly(descent((3.5, 0.0, ground_z + 0.05)), ground_z)
    assert outcome is Outcome.LANDED and ok
    assert err.xy_m == pytest.approx(3.5) and err.z_m == pytest.approx(-0.05)


def test_absolute_z_would_have_failed_the_same_landing():
    # the case: standing on the pad at local z -1.09; judged against z = 0 it was 1.09 m "up"
    outcome, err, ok = fly(descent((1.35, 0.0, -1.09)), ground_z_m=0.0)
    assert outcome is Outcome.LANDED and not ok and err.z_m == pytest.approx(1.09)
    assert fly(descent((1.35, 0.0, -1.09)), ground_z_m=-1.09)[2]


def test_roof_landing_fails():
    # on the ground per the autopilot, disarmed, over the pad, but 3 m above the take-off ground
    outcome, err, ok = fly(descent((0.5, 0.5, -1.09 - 3.0)), ground_z_m=-1.09)
    assert outcome is Outcome.LANDED and not ok and err.z_m == pytest.approx(3.0)


def test_hover_one_metre_up_fails():
    # never ON_GROUND: the trial times out in the air 1 m over the pad centre
    samples = [truth(float(t), (0.0, 0.0, -1.09 - 1.0), False, True) for t in range(200)]
    outcome, err, ok = fly(samples, ground_z_m=-1.09, timeout_s=150.0)
    assert outcome is Outcome.TIMEOUT and not ok
    assert err.xy_m == 0.0 and err.z_m == pytest.approx(1.0)  # inside 1 m, yet not landed: a failure


def test_landing_outside_4_m_fails_and_rest_height_is_taken_out_once():
    assert not fly(descent((4.2, 0.0, 0.0)), 0.0)[2]
    # our SITL: the CG stands 1.2 m over the gear, local z -1.2 at rest on the pad
    outcome, err, ok = fly(descent((1.0, 1.0, -1.2)), ground_z_m=-1.2, rest_height_m=1.2)
    assert ok and err.z_m == pytest.approx(0.0)


def test_barometer_judges_height_when_the_estimate_wandered():
    # PX4 SIH, trial 1 of the 10 in docs/px4.md: standing on the pad, the estimate 1.61 m "up"
    samples = descent((0.56, 0.0, 0.621 - 1.61))
    assert not fly(samples, ground_z_m=0.621)[2]  # by the estimate alone: a false failure
    outcome, err, ok = fly(samples, ground_z_m=0.621, baro_height_m=0.03)
    assert outcome is Outcome.LANDED and ok and err.z_m == pytest.approx(0.03)


def test_roof_landing_fails_by_the_barometer_too():
    outcome, err, ok = fly(descent((0.5, 0.5, -3.0)), ground_z_m=0.0, baro_height_m=3.05)
    assert outcome is Outcome.LANDED and not ok and err.z_m == pytest.approx(3.05)
    # a pad set 3 m up on purpose (--pad-offset-ned 0 0 -3): the same roof is the pad
    assert fly(descent((0.5, 0.5, -3.0)), ground_z_m=0.0, baro_height_m=3.05, pad=(0.0, 0.0, -3.0))[2]
