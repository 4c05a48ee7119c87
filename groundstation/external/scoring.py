"""Scoring a landing from an external autopilot's own telemetry: no ground truth, so judged against the
ground the vehicle stood on before take-off.

What is measured: the autopilot's local position estimate (forwarded as ``sim/truth`` by the camera
server), its landed state (EXTENDED_SYS_STATE), arming (HEARTBEAT) and barometric altitude (ALTITUDE's
``altitude_monotonic``, PX4's barometer). PX4's altitude estimate wanders with its GNSS height (PX4 SIH:
local z at rest -1.09 m after one flight where it started near 0; over 10 flights the estimate put the
vehicle standing on the pad up to 1.6 m above or below it), so an absolute z is not the ground. Each
trial reads the ground before its take-off (``ready.GroundReference``: local z and barometer at rest on
the pad) and scores the vertical error as the height above that ground at rest after the landing, by
the barometer when the autopilot streams one (rest to rest, a minute or two apart: weather drift is
centimetres, and the rotors are stopped both times), else by the estimate (plus the pad's offset, minus
the rest height). A trial succeeds only if the autopilot also reports the vehicle landed (ON_GROUND) and
disarmed. Taken together: a landing on the pad passes, a landing on a roof (ON_GROUND, metres above the
take-off ground) fails, and a hover 1 m up (not ON_GROUND) fails.

How far to trust it (no ground truth): the horizontal error is the estimate's, GNSS-grade (PX4 SIH:
within 0.4 m of SIH's truth over the flights in docs/px4.md); the barometric height is good to about
0.1 m in SIH. Only a simulator's truth can check it: our SITL's (tests/e2e/test_external_autopilot.py)
or PX4 SIH's HIL_STATE_QUATERNION (docs/px4.md).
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
    last: SimTruth | None, landed_and_disarmed: bool, scoring: ScoringConfig,
    baro_height_m: float | None = None, pad_d_m: float = 0.0,
) -> tuple[FinalError | None, bool, FinalError | None]:  # fmt: skip
    """(error, success, error by the estimate alone) of a trial's final sample in the ground frame: on the
    ground per the autopilot, disarmed, within the radius and the vertical tolerance of the pad. The
    vertical error is the barometer's height above the take-off ground (``baro_height_m``, rest to rest)
    less the pad's height when there is one, else the estimate's."""
    if last is None:
        return None, False, None
    by_estimate = final_error(last.pos_ned_m, last.pad_ned_m, scoring)
    err = by_estimate if baro_height_m is None else FinalError(by_estimate.xy_m, baro_height_m + pad_d_m)
    ok = landed_and_disarmed and last.landed and not last.armed and is_success(err, scoring)
    return err, ok, by_estimate
