"""Scoring a landing from an external autopilot's own telemetry: no ground truth, so judged against the
ground the vehicle stood on before take-off.

What is measured: the autopilot's local position estimate (forwarded as ``sim/truth`` by the camera
server), its landed state (EXTENDED_SYS_STATE) and arming (HEARTBEAT). PX4's altitude estimate drifts
(after one SIH flight its local z at rest read -1.09 m where it had started near 0), so an absolute z
is not the ground. Instead each trial reads the local z at rest on the pad before its take-off
(``ready.GroundReference``) and scores the vertical error as the height above that ground (plus the
pad's offset, minus the rest height); a trial succeeds only if the autopilot also reports the vehicle
landed (ON_GROUND) and disarmed. Taken together: a landing on the pad passes, a landing on a roof
(ON_GROUND, but metres above the take-off ground) fails, and a hover 1 m up (not ON_GROUND) fails.

How far to trust it: the horizontal error is the estimate's, which on a real vehicle is GNSS-grade
(metre-level) and drifts little over a flight; the vertical error still carries the estimate's drift
*during* the trial (the reference removes the drift of earlier flights, not this one's), so it is
accurate to the altitude drift of one flight, a fraction of a metre in the PX4 SIH runs measured in
docs/px4.md. Only our own SITL standing in for the autopilot can check it against truth
(tests/e2e/test_external_autopilot.py does).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from groundstation.campaign.config import ScoringConfig
from groundstation.campaign.scoring import FinalError, final_error, is_success
from msgs import SimTruth


def in_ground_frame(tr: SimTruth, ground_z_m: float, pad_offset_ned_m: Sequence[float]) -> SimTruth:
    """``tr`` with local z measured from the take-off ground's surface (``ground_z_m``: the local z at rest
    there plus the rest height) and the pad where the run put it (its N, E; its D from that surface):
    what campaign scoring expects (``final_error`` takes the rest height out again)."""
    n, e, d = tr.pos_ned_m
    return dataclasses.replace(
        tr, pos_ned_m=(n, e, d - ground_z_m), pad_ned_m=tuple(float(x) for x in pad_offset_ned_m)
    )


def judge(
    last: SimTruth | None, landed_and_disarmed: bool, scoring: ScoringConfig
) -> tuple[FinalError | None, bool]:
    """(error, success) of a trial's final sample in the ground frame: on the ground per the autopilot,
    disarmed, and within the radius and the vertical tolerance of the pad."""
    if last is None:
        return None, False
    err = final_error(last.pos_ned_m, last.pad_ned_m, scoring)
    ok = landed_and_disarmed and last.landed and not last.armed and is_success(err, scoring)
    return err, ok
