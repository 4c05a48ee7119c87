"""PX4 behaviours a ground station meets before arming, as options (all off by default).

Observed on PX4 SITL/SIH (../shared/DESIGN.md, "A real PX4 SITL (SIH), as observed"):
- right after an auto-disarm on landing, ARM is answered MAV_RESULT_TEMPORARILY_REJECTED with
  STATUSTEXT "Arming denied: Resolve system health failures first" until the health checks pass again
  (``SIM_DISARM_HLTH`` seconds here);
- when the onboard (mission computer) link has been seen and then stays silent for ``COM_OBC_LOSS_T``,
  PX4 says "Connection to mission computer lost" and refuses to arm until that link is back;
- its altitude estimate drifts over a flight: ``SIM_Z_DRIFT`` adds a bias to the reported local z
  (and the altitudes derived from it) that grows while the vehicle is airborne; the truth is unchanged.

Pure: the caller passes the times (sim time for the autopilot, wall time for the link, as heartbeats
run on the wall clock). Health failures are reasons (strings), empty when healthy.
"""

from __future__ import annotations

import math

from msgs.lockstep import elapsed_s
from sitl.autopilot.params import ParamStore

ARM_DENIED_HEALTH = "Arming denied: Resolve system health failures first"
MISSION_COMPUTER_LOST = "Connection to mission computer lost"
MISSION_COMPUTER_REGAINED = "Onboard controller regained"


class PreflightHealth:
    """Health failures that block arming, and the drifting altitude estimate."""

    def __init__(self, params: ParamStore) -> None:
        self.params = params
        self._settle_until_s = -math.inf  # sim time until which the post-disarm failure holds
        self._onboard_seen_wall_s: float | None = None
        self.onboard_lost = False
        self.alt_bias_m = 0.0  # reported local z minus true local z
        self._last_t_s: float | None = None

    # ---- events ------------------------------------------------------------------------------
    def on_auto_disarm(self, t_s: float) -> None:
        hold = self.params["SIM_DISARM_HLTH"]
        if hold > 0:
            self._settle_until_s = t_s + hold

    def on_onboard_heartbeat(self, wall_s: float) -> bool:
        """A heartbeat on the onboard link; True when it ends a loss (the link is back)."""
        self._onboard_seen_wall_s = wall_s
        back, self.onboard_lost = self.onboard_lost, False
        return back

    def check_onboard(self, wall_s: float) -> bool:
        """True once, when a link that was seen has been silent for COM_OBC_LOSS_T (< 0: never)."""
        timeout = self.params["COM_OBC_LOSS_T"]
        if timeout < 0 or self._onboard_seen_wall_s is None or self.onboard_lost:
            return False
        if wall_s - self._onboard_seen_wall_s > timeout:
            self.onboard_lost = True
            return True
        return False

    def advance(self, t_s: float, airborne: bool) -> None:
        """Grow the altitude bias at SIM_Z_DRIFT while airborne (called every control tick)."""
        if self._last_t_s is not None and airborne and t_s > self._last_t_s:
            self.alt_bias_m += self.params["SIM_Z_DRIFT"] * elapsed_s(t_s, self._last_t_s)
        self._last_t_s = t_s

    def rewind(self) -> None:
        """A scenario reset (time may jump back): no pending failure, no bias."""
        self._settle_until_s, self.alt_bias_m, self._last_t_s = -math.inf, 0.0, None

    # ---- queries -----------------------------------------------------------------------------
    def reported_failures(self) -> list[str]:
        """The failures SYS_STATUS shows (its pre-arm bit). The post-disarm one is found only when an arm
        request runs the checks (as PX4's arming-time checks are): a GCS that saw "ready" is still refused
        and must retry."""
        return ["mission computer link lost"] if self.onboard_lost else []

    def failures(self, t_s: float) -> list[str]:
        """Every failure an arm request meets at sim time ``t_s``."""
        out = []
        if t_s < self._settle_until_s:
            out.append("health checks settling after disarm")
        if self.onboard_lost:
            out.append("mission computer link lost")
        return out
