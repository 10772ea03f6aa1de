"""Lockstep: time from the caller, deterministic replays, the companion's LockstepClock."""

from __future__ import annotations

import math

from pymavlink import mavutil

from companion.clock import LockstepClock
from conftest import NAN, connect
from sitl.vehicle import SimulatedVehicle, VehicleParams

M = mavutil.mavlink


def scripted_flight(seed: int) -> list[tuple]:
    """One flight over MAVLink with gusts; returns (time, pose) samples."""
    params = VehicleParams(gust_sigma_mps=1.0)
    samples = []
    for client in connect("px4", params, seed=seed):
        v = client.vehicle
        client.run(4.0)
        client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        client.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
        client.run(4.0)
        client.stream_velocity(0.5, 1.0, 0.0, 0.0, 0.2)
        client.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)
        for _ in range(10):
            client.stream_velocity(0.2, 1.0, 0.5, 0.0, 0.2)
            samples.append((v.time_s, v.pose, v.velocity_ned))
    return samples


def test_same_seed_and_traffic_replays_exactly_and_another_seed_differs():
    a, b, c = scripted_flight(5), scripted_flight(5), scripted_flight(6)
    assert a == b
    assert a != c


def test_time_advances_only_with_the_caller_in_whole_physics_steps():
    v = SimulatedVehicle(mavlink_url=None)
    for _ in range(7):
        v.advance(0.003)  # below one 5 ms step: fractions carry over
    assert math.isclose(v.time_s, 0.02)
    v.advance(0.0)
    assert math.isclose(v.time_s, 0.02)


def test_lockstep_clock_drives_the_vehicle():
    v = SimulatedVehicle(mavlink_url=None)
    clock = LockstepClock(v.advance, tick_s=0.01)
    clock.sleep(4.0)
    assert math.isclose(v.time_s, clock.now()) and math.isclose(clock.now(), 4.0)
    assert v.commander.arm(v.time_s).value == "accepted"


def test_reset_between_trials_keeps_the_link_its_stream_rates_and_the_clock():
    for client in connect("px4"):
        v = client.vehicle
        client.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                       200_000)
        client.run(4.0)
        client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        client.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN)
        client.run(3.0)
        last_ms = [m for m in client.received if m.get_type() == "ATTITUDE"][-1].time_boot_ms
        v.reset()
        got = client.run(1.0)
        assert not v.armed and v.pose.altitude_m == 0.0
        assert sum(1 for m in got if m.get_type() == "LOCAL_POSITION_NED") in (5, 6)
        assert min(m.time_boot_ms for m in got if m.get_type() == "ATTITUDE") > last_ms
        assert client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
