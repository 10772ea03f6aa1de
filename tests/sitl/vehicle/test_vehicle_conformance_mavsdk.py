"""Conformance (b): the real MAVSDK (4.x, in-process asyncio API) flies the PX4 personality.

The vehicle free-runs in real time at a speed factor (MAVSDK's own timeouts are on the wall
clock; it copes with a vehicle whose clock runs 4x faster). About 5 s of wall time.
"""

from __future__ import annotations

import asyncio
import math
import threading

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync, VelocityBodyYawspeed
from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

from conftest import free_udp_port, horizontal_speed
from sitl.vehicle import SimulatedVehicle

SPEED_FACTOR = 4.0
TAKEOFF_ALTITUDE_M = 4.0


async def _first(generator, predicate, timeout_s: float):
    async def scan():
        async for value in generator:
            if predicate(value):
                return value
    return await asyncio.wait_for(scan(), timeout_s)


async def _fly(vehicle: SimulatedVehicle, port: int, start_vehicle) -> dict:
    seen: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        start_vehicle()
        system = await mavsdk.first_autopilot(timeout_s=5.0)
        assert system is not None
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        offboard = OffboardAsync(system)

        health = await _first(telemetry.subscribe_health(), lambda h: h.is_armable, 10.0)
        assert health.is_global_position_ok and health.is_home_position_ok
        position = await _first(telemetry.subscribe_position(),
                                lambda p: math.isfinite(p.latitude_deg), 3.0)
        seen["position"] = position
        seen["mode_at_boot"] = await _first(telemetry.subscribe_flight_mode(), lambda m: True, 3.0)

        await action.set_takeoff_altitude(TAKEOFF_ALTITUDE_M)  # PARAM_SET MIS_TAKEOFF_ALT
        assert await action.get_takeoff_altitude() == TAKEOFF_ALTITUDE_M
        await action.arm()
        await _first(telemetry.subscribe_armed(), bool, 3.0)
        await action.takeoff()
        await _first(telemetry.subscribe_in_air(), bool, 5.0)
        await _first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 10.0)
        seen["takeoff_altitude_m"] = vehicle.pose.altitude_m

        await offboard.set_velocity_body(VelocityBodyYawspeed(2.0, 0.0, 0.0, 30.0))
        await offboard.start()
        await _first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD, 3.0)
        yaw0, t0 = vehicle.pose.yaw_rad, vehicle.time_s
        while vehicle.time_s < t0 + 3.0:  # 3 s simulated, however the machine paces it
            await asyncio.sleep(0.02)
        seen["turned_deg"] = math.degrees((vehicle.pose.yaw_rad - yaw0) % (2 * math.pi))
        seen["speed_mps"] = horizontal_speed(vehicle)
        vn, ve, _ = vehicle.velocity_ned
        seen["track_minus_heading"] = math.remainder(math.atan2(ve, vn) - vehicle.pose.yaw_rad,
                                                     2 * math.pi)

        await offboard.stop()  # MAVSDK switches to Hold (AUTO.LOITER)
        await _first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 3.0)
        await action.hold()
        seen["hold_mode"] = vehicle.mode
        await action.land()
        await _first(telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.LAND, 3.0)
        await _first(telemetry.subscribe_in_air(), lambda air: not air, 20.0)
        await _first(telemetry.subscribe_armed(), lambda armed: not armed, 10.0)
    return seen


def test_mavsdk_connects_reads_telemetry_arms_takes_off_flies_offboard_and_lands():
    port = free_udp_port()
    vehicle = SimulatedVehicle(mavlink_url=f"udpout:127.0.0.1:{port}", seed=3)
    stop = threading.Event()
    runner = threading.Thread(target=vehicle.run_realtime, args=(SPEED_FACTOR, stop), daemon=True)
    try:
        seen = asyncio.run(asyncio.wait_for(_fly(vehicle, port, runner.start), 60.0))
    finally:
        stop.set()
        if runner.is_alive():
            runner.join(5.0)
        vehicle.close()
    par = vehicle.params
    print(seen)  # shown by pytest when an assertion below fails
    assert abs(seen["position"].latitude_deg - par.home_lat_deg) < 1e-4
    assert abs(seen["position"].absolute_altitude_m - par.home_alt_amsl_m) < 1.0
    assert seen["mode_at_boot"] == FlightMode.POSCTL
    assert abs(seen["takeoff_altitude_m"] - TAKEOFF_ALTITUDE_M) < 0.3
    assert 40 < seen["turned_deg"] < 120       # 30 deg/s for ~3 s simulated
    assert seen["speed_mps"] > 1.2  # 2 m/s asked; PX4 SIH makes about 75 % of it in seconds
    assert abs(seen["track_minus_heading"]) < math.radians(30)  # body frame follows the yaw
    assert seen["hold_mode"] == "AUTO.LOITER"
    assert not vehicle.armed and vehicle.pose.altitude_m < 0.01
