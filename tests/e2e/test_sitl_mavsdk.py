"""An unmodified MAVSDK 4.x client flies the SITL as it would a PX4: health, arm, takeoff, offboard
(VelocityNedYaw, then VelocityBodyYawspeed), land, auto-disarm. Real processes over loopback UDP."""

import asyncio
import math
import time

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityBodyYawspeed, VelocityNedYaw
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from tests.sitl_harness import SimLink, SitlProcessHandle

pytestmark = pytest.mark.e2e

ON_GROUND = 1  # MAVSDK LandedState.ON_GROUND


async def _first(agen):
    async for item in agen:
        return item


async def _wait_for(agen, pred, timeout_s):
    async def run():
        async for item in agen:
            if pred(item):
                return item

    return await asyncio.wait_for(run(), timeout_s)


async def _mission(port: int, sim: SimLink) -> dict:
    out: dict = {}
    async with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await m.first_autopilot(timeout_s=10.0)
        assert system is not None, "no autopilot discovered"
        tel, act, off = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)
        await _wait_for(tel.subscribe_health(),
                        lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable, 15.0)  # fmt: skip
        await act.arm()
        await act.takeoff()
        await _wait_for(tel.subscribe_position_velocity_ned(), lambda p: p.position.down_m < -9.0, 30.0)
        await _wait_for(tel.subscribe_flight_mode(), lambda f: f.name == "HOLD", 10.0)
        await off.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await off.start()
        out["mode_offboard"] = (await _first(tel.subscribe_flight_mode())).name
        start = sim.latest()  # distances over sim time: a loaded machine may run realtime a bit slow
        await off.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
        while sim.latest().t_s < start.t_s + 5.0:
            await asyncio.sleep(0.02)
        after = sim.latest()
        out["north_moved_m"] = after.pos_ned_m[0] - start.pos_ned_m[0]
        out["east_moved_m"] = after.pos_ned_m[1] - start.pos_ned_m[1]
        out["north_speed_m_s"] = after.vel_ned_m_s[0]
        await off.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 10.0))  # turn right at 10 deg/s
        yaw0 = (await _first(tel.subscribe_attitude_euler())).yaw_deg
        await asyncio.sleep(3.0)
        out["yawed_deg"] = ((await _first(tel.subscribe_attitude_euler())).yaw_deg - yaw0 + 180) % 360 - 180
        await act.land()
        t_land = time.monotonic()
        await _wait_for(tel.subscribe_landed_state(), lambda s: int(s) == ON_GROUND, 60.0)
        out["landed_after_s"] = time.monotonic() - t_land
        await _wait_for(tel.subscribe_armed(), lambda a: not a, 5.0)
        out["disarmed_after_s"] = time.monotonic() - t_land
        out["final_down_m"] = (await _first(tel.subscribe_position_velocity_ned())).position.down_m
    return out


def test_mavsdk_takeoff_offboard_land():
    with SitlProcessHandle("--no-camera") as sitl:
        sim = SimLink(sitl.ports.zenoh_endpoint)
        try:
            r = asyncio.run(asyncio.wait_for(_mission(sitl.ports.offboard, sim), 150.0))
        except BaseException:
            print(sitl.log_tail())
            raise
        finally:
            sim.close()
    assert r["mode_offboard"] == "OFFBOARD"
    # 10 m ideal; the vehicle ramps its velocity demand at 3 m/s^2 (PX4 MPC_ACC_HOR, configs/vehicle.yaml), tilts
    # ahead on half the demanded acceleration and lags ~0.5 s more: 8-12 m (the issue), by then at 2 m/s
    assert 8.0 <= r["north_moved_m"] <= 12.0, r
    assert 1.7 <= r["north_speed_m_s"] <= 2.3, r
    assert abs(r["east_moved_m"]) < 1.0, r
    assert 15.0 <= r["yawed_deg"] <= 45.0, r  # 10 deg/s for 3 s, after the rate limit's ramp
    # 10 m at 1.5 -> 0.7 m/s plus 1 s land trigger: 10-25 s, disarm 2 s (COM_DISARM_LAND) later
    assert 8.0 <= r["landed_after_s"] <= 30.0, r
    assert r["disarmed_after_s"] - r["landed_after_s"] < 4.0, r
    assert math.isfinite(r["final_down_m"]) and r["final_down_m"] > -2.0, r
