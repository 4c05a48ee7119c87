"""The companion pairs a frame with attitude telemetry at its stamp (``AutopilotLink.pose_at``), and a new
landing takes only attitude received after its 'land' (``forget_pose``): after a simulator reset the old
state and the new one are both stamped at the reset time."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

from companion.autopilot_link import AutopilotLink
from companion.config import LinkConfig

T_US = 296_000_000  # a reset at 296 s of sim time


def _attitude(yaw_z: float, stamp_us: int) -> SimpleNamespace:
    """An ATTITUDE_QUATERNION as MAVSDK hands it to the telemetry callback (w, x, y, z, timestamp_us)."""
    return SimpleNamespace(w=1.0, x=0.0, y=0.0, z=yaw_z, timestamp_us=stamp_us)


def test_a_new_landing_waits_for_attitude_received_after_its_command():
    async def scenario() -> None:
        link = AutopilotLink(LinkConfig(), "udpin://127.0.0.1:0", 1)
        link._on_attitude(_attitude(-1.2e-5, T_US))  # the previous trial's last state, at the reset time
        assert await link.pose_at(T_US, 0.05)  # within a landing, a stamp at the frame's is fresh
        link.forget_pose()  # 'land' after the reset
        assert not await link.pose_at(T_US, 0.05)  # the old state no longer counts, though stamped T
        assert link.stale_poses_skipped == 1

        async def new_state_arrives() -> None:
            await asyncio.sleep(0.02)
            link._on_attitude(_attitude(0.0, T_US))
            async with link._updated:
                link._updated.notify_all()

        waiter = asyncio.create_task(link.pose_at(T_US, 1.0))
        await new_state_arrives()
        assert await waiter and link.telemetry.q_wxyz == (1.0, 0.0, 0.0, 0.0)
        link._on_attitude(_attitude(0.0, T_US + 100_000))
        assert await link.pose_at(T_US + 100_000, 0.05)  # later frames: the stamp rule alone
        assert not await link.pose_at(T_US + 200_000, 0.05)  # a stamp not yet reached still waits
        assert link.stale_poses_skipped == 2  # the waiter above found the old state first, then the new

    asyncio.run(scenario())
