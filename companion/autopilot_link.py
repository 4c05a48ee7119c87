"""The autopilot link: MAVSDK (native binding, ``mavsdk.asyncio``) telemetry cache and commands.

Works with any MAVSDK URL (``udpin://0.0.0.0:14540``, ``serial:///dev/ttyACM0:921600``, ``tcpout://...``):
the same code flies the SITL and a real PX4. One task per telemetry stream keeps ``Telemetry`` current;
``pose_at(stamp_us)`` waits (briefly) for attitude telemetry stamped at or after a camera frame's stamp,
so the pose used for a frame is the pose the frame was taken from (in lockstep the SITL sends that
telemetry before the frame; on a real aircraft it arrives within a telemetry period). MAVSDK itself
re-connects a link that went quiet; ``connected`` follows its connection state.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass

import numpy as np
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkError
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync

from companion.config import LinkConfig
from companion.mission import VehicleView
from msgs.profiling import name_os_thread

log = logging.getLogger(__name__)

TIME_BOOT_RESOLUTION_US = 1000  # ATTITUDE_QUATERNION carries time_boot_ms


@dataclass
class Telemetry:
    """The newest value of each stream (None until the first one arrives)."""

    connected: bool = False
    attitude_stamp_us: int = -1
    attitude_count: int = 0  # attitude messages received so far (pose_at's "received after" rule)
    q_wxyz: tuple[float, float, float, float] | None = None
    pos_ned_m: np.ndarray | None = None
    vel_ned_m_s: np.ndarray | None = None
    range_m: float | None = None
    armed: bool = False
    in_air: bool = False
    landed_state: LandedState = LandedState.UNKNOWN
    flight_mode: FlightMode = FlightMode.UNKNOWN
    healthy: bool = False

    def view(self, camera_above_range_zero_m: float = 0.0) -> VehicleView:
        """``height_m`` is the camera's height: the rangefinder plus its offset, else relative altitude."""
        height = None if self.range_m is None else self.range_m + camera_above_range_zero_m
        if height is None and self.pos_ned_m is not None:
            height = -float(self.pos_ned_m[2])  # relative altitude: pad assumed at home altitude
        return VehicleView(
            t_s=max(self.attitude_stamp_us, 0) * 1e-6,
            connected=self.connected,
            healthy=self.healthy,
            armed=self.armed,
            in_air=self.in_air,
            on_ground=self.landed_state == LandedState.ON_GROUND,
            offboard=self.flight_mode == FlightMode.OFFBOARD,
            q_wxyz=self.q_wxyz,
            pos_ned_m=self.pos_ned_m,
            height_m=height if height is not None and height > 0 else None,
            range_m=self.range_m,
        )


class AutopilotLink:
    def __init__(self, cfg: LinkConfig, url: str, sysid: int):
        self.cfg = cfg
        self.url = url
        self.sysid = sysid
        self.telemetry = Telemetry()
        self._updated = asyncio.Condition()
        self._mavsdk: Mavsdk | None = None
        self._system = None
        self._tm: TelemetryAsync | None = None
        self.action: ActionAsync | None = None
        self.offboard: OffboardAsync | None = None
        self._min_attitude_count = 0
        self.stale_poses_skipped = 0  # frames whose stamp-fresh attitude came before forget_pose

    async def connect(self) -> None:
        conf = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        conf.system_id = self.cfg.mavsdk_system_id or self.sysid
        conf.component_id = self.cfg.mavsdk_component_id
        name_os_thread("mavsdk")  # MAVSDK's own threads, started now, inherit this name (cost budget)
        try:
            self._mavsdk = Mavsdk(conf)
            await self._mavsdk.add_any_connection(self.url)
        finally:
            name_os_thread("comp-loop")
        log.info("link: listening on %s for an autopilot", self.url)
        while (system := await self._mavsdk.first_autopilot(timeout_s=self.cfg.connect_timeout_s)) is None:
            log.warning(
                "link: no autopilot on %s for %.0f s; still waiting", self.url, self.cfg.connect_timeout_s
            )
        self._system = system
        self.telemetry.connected = True
        self._tm = TelemetryAsync(self._system)
        self.action = ActionAsync(self._system)
        self.offboard = OffboardAsync(self._system)
        for setter in (self._tm.set_rate_attitude_quaternion, self._tm.set_rate_position_velocity_ned):
            try:
                await setter(self.cfg.telemetry_rate_hz)
            except MavsdkError as exc:  # the SITL streams at its own rate anyway
                log.info("link: %s refused (%s); using the default rate", setter.__name__, exc)
        log.info("link: autopilot found on %s", self.url)

    def close(self) -> None:
        for plugin in (self.offboard, self.action, self._tm):
            if plugin is not None:
                plugin.destroy()
        if self._mavsdk is not None:
            self._mavsdk.destroy()

    # --- telemetry ---------------------------------------------------------------------------------

    def stream_tasks(self) -> list:
        """Coroutines, one per stream, to run in the caller's TaskGroup."""
        return [
            self._follow(self._system.is_connected_state(), self._on_connected),
            self._follow(self._tm.subscribe_attitude_quaternion(), self._on_attitude, notify=True),
            self._follow(self._tm.subscribe_position_velocity_ned(), self._on_pos_vel),
            self._follow(self._tm.subscribe_distance_sensor(), self._on_range),
            self._follow(self._tm.subscribe_armed(), self._set("armed")),
            self._follow(self._tm.subscribe_in_air(), self._set("in_air")),
            self._follow(self._tm.subscribe_landed_state(), self._set("landed_state")),
            self._follow(self._tm.subscribe_flight_mode(), self._set("flight_mode")),
            self._follow(self._tm.subscribe_health(), self._on_health),
        ]

    async def _follow(self, stream, handler, notify: bool = False) -> None:
        """Keep one field current; ``notify`` wakes ``pose_at`` waiters (only the attitude stamp matters
        to them, so the other streams skip the condition's lock)."""
        async for value in stream:
            handler(value)
            if notify:
                async with self._updated:
                    self._updated.notify_all()

    def _set(self, name: str):
        return lambda value: setattr(self.telemetry, name, value)

    def _on_connected(self, connected: bool) -> None:
        if connected != self.telemetry.connected:
            log.warning("link: autopilot %s", "reconnected" if connected else "lost")
        self.telemetry.connected = connected

    def _on_attitude(self, q) -> None:
        self.telemetry.q_wxyz = (q.w, q.x, q.y, q.z)
        self.telemetry.attitude_stamp_us = int(q.timestamp_us)
        self.telemetry.attitude_count += 1

    def forget_pose(self) -> None:
        """The next ``pose_at`` takes only attitude received from now on, whatever its stamp.

        Called when a landing starts: a simulator reset to a new start puts two states on one instant
        (the old one, sent before the reset, and the new one, sent with the first frame, both stamped
        at the reset time), and the stamp alone cannot tell them apart. The old one is sent before the
        reset is acknowledged, two request round trips ahead of the 'land' that follows it. Without this
        rule the first frame was sometimes paired with it, when the frame overtook the new state's
        telemetry: the previous trial's final heading became the new landing's yaw setpoint."""
        self._min_attitude_count = self.telemetry.attitude_count + 1

    def _on_pos_vel(self, pv) -> None:
        p, v = pv.position, pv.velocity
        self.telemetry.pos_ned_m = np.array([p.north_m, p.east_m, p.down_m])
        self.telemetry.vel_ned_m_s = np.array([v.north_m_s, v.east_m_s, v.down_m_s])

    def _on_range(self, ds) -> None:
        r = ds.current_distance_m
        ok = math.isfinite(r) and ds.minimum_distance_m <= r <= ds.maximum_distance_m
        self.telemetry.range_m = float(r) if ok else None

    def _on_health(self, h) -> None:
        self.telemetry.healthy = bool(h.is_local_position_ok and h.is_home_position_ok)

    async def pose_at(self, stamp_us: int, timeout_s: float) -> bool:
        """Wait until attitude telemetry is stamped at or after ``stamp_us`` (and received after the last
        ``forget_pose``); False on timeout."""

        def stamped() -> bool:
            return self.telemetry.attitude_stamp_us + TIME_BOOT_RESOLUTION_US > stamp_us

        def fresh() -> bool:
            return self.telemetry.attitude_count >= self._min_attitude_count and stamped()

        if fresh():
            return True
        if stamped():  # the state before a reset, at the frame's stamp: skipped (counted)
            self.stale_poses_skipped += 1
        try:
            async with self._updated:
                await asyncio.wait_for(self._updated.wait_for(fresh), timeout_s)
            return True
        except TimeoutError:
            return False

    # --- commands ----------------------------------------------------------------------------------

    async def send_velocity(self, vel_ned_m_s: np.ndarray, yaw_deg: float) -> None:
        n, e, d = (float(x) for x in vel_ned_m_s)
        await self.offboard.set_velocity_ned(VelocityNedYaw(n, e, d, float(yaw_deg)))
