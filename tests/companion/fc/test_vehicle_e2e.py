"""End to end: the client flies the built-in vehicle over its real MAVLink UDP endpoint in lockstep.

The vehicle's true pose (``vehicle.pose``) is the referee; the client only sees telemetry.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.clock import LockstepClock
from companion.fc import (CommandRejected, FlightController, ModeChangeError,
                          open_flight_controller)

vehicle_module = pytest.importorskip("sitl.vehicle.vehicle", reason="built-in vehicle not merged")
SimulatedVehicle = vehicle_module.SimulatedVehicle

TICK_S = 0.01


def open_pair(autopilot: str, seed: int = 3):
    vehicles = []
    clock = LockstepClock(lambda dt: vehicles[0].advance(dt), tick_s=TICK_S)
    fc = open_flight_controller("udpin://127.0.0.1:0", clock)
    vehicle = SimulatedVehicle(autopilot=autopilot,
                               mavlink_url=f"udpout:127.0.0.1:{fc.local_port}", seed=seed)
    vehicle.open()
    vehicles.append(vehicle)
    return fc, vehicle


@pytest.fixture(params=["px4", "ardupilot"])
def pair(request):
    fc, vehicle = open_pair(request.param)
    yield request.param, fc, vehicle
    fc.close()
    vehicle.close()


def fly_for(fc: FlightController, seconds: float,
            setpoint: tuple[float, float, float, float] | None = None) -> None:
    """The session's loop in small: poll every tick, renew ``setpoint`` at a DUT's 10 Hz."""
    end = fc.clock.now() + seconds
    next_setpoint = fc.clock.now()
    while fc.clock.now() < end:
        if setpoint is not None and fc.clock.now() >= next_setpoint:
            fc.send_velocity_body(*setpoint)
            next_setpoint += 0.1
        fc.clock.sleep(TICK_S)
        fc.poll()


def horizontal_move(vehicle, fc: FlightController, seconds: float,
                    setpoint: tuple[float, float, float, float]) -> np.ndarray:
    start = vehicle.pose.position_ned[:2].copy()
    fly_for(fc, seconds, setpoint)
    return vehicle.pose.position_ned[:2] - start


def assert_direction(moved: np.ndarray, heading_rad: float) -> None:
    expected = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    distance = float(np.linalg.norm(moved))
    assert distance > 0.5, f"barely moved: {moved}"
    assert float(moved @ expected) / distance > 0.95, f"moved {moved}, expected along {expected}"


def test_a_whole_flight_both_personalities(pair) -> None:
    autopilot, fc, vehicle = pair
    fc.connect(timeout_s=10)
    assert fc.autopilot == autopilot
    fc.wait_ready(timeout_s=90, need_rangefinder=True)
    assert fc.telemetry.pose is not None and fc.telemetry.distance_time_s is not None
    if autopilot == "px4":
        assert fc.telemetry.distance_m is None  # PX4 reads 0 before the first takeoff

    fc.arm()
    assert fc.telemetry.armed
    fc.takeoff(3.0)
    assert vehicle.pose.altitude_m == pytest.approx(3.0, abs=0.4)
    assert fc.telemetry.distance_m == pytest.approx(vehicle.pose.altitude_m, abs=0.3)

    yaw = math.radians(60)
    fc.fly_to(2.0, -1.0, 4.0, yaw)
    assert vehicle.pose.position_ned == pytest.approx([2.0, -1.0, -4.0], abs=0.5)
    assert vehicle.pose.yaw_rad == pytest.approx(yaw, abs=0.08)

    fc.start_offboard()
    assert fc.telemetry.mode == ("OFFBOARD" if autopilot == "px4" else "GUIDED")
    for forward, right, heading in ((1.0, 0.0, yaw), (0.0, 1.0, yaw + math.pi / 2),
                                    (-1.0, 0.0, yaw + math.pi)):
        assert_direction(horizontal_move(vehicle, fc, 2.0, (forward, right, 0.0, 0.0)), heading)
        fly_for(fc, 1.5, (0.0, 0.0, 0.0, 0.0))

    altitude = vehicle.pose.altitude_m
    fly_for(fc, 2.0, (0.0, 0.0, 0.5, 0.0))  # down is positive
    assert vehicle.pose.altitude_m < altitude - 0.6

    yaw_before = vehicle.pose.yaw_rad
    fly_for(fc, 2.0, (0.0, 0.0, 0.0, 0.4))  # positive yaw rate turns clockwise
    assert math.remainder(vehicle.pose.yaw_rad - yaw_before, 2 * math.pi) > 0.5

    fc.hold()
    fly_for(fc, 1.0)
    held, believed = vehicle.pose.position_ned.copy(), fc.telemetry.pose.position_ned.copy()
    fly_for(fc, 3.0)  # no setpoints: the autopilot holds what it believes, the estimate drifts
    assert np.linalg.norm(fc.telemetry.pose.position_ned - believed) < 0.3
    assert np.linalg.norm(vehicle.pose.position_ned - held) < 1.5

    fc.land()
    fc.wait_landed(timeout_s=60)
    assert fc.telemetry.armed is False
    assert vehicle.pose.altitude_m == pytest.approx(0.0, abs=0.15)
    if autopilot == "px4":
        fly_for(fc, 0.5)
        assert fc.telemetry.distance_m is None  # 65524-65535 cm after touchdown


def test_refused_commands_raise_with_the_result_name(pair) -> None:
    autopilot, fc, _ = pair
    fc.connect(timeout_s=10)
    if autopilot == "px4":  # pre-arm checks pass about 4 s after boot
        with pytest.raises(CommandRejected) as info:
            fc.arm()
        assert (info.value.command, info.value.result) == (
            "COMPONENT_ARM_DISARM", "TEMPORARILY_REJECTED")
        return
    # ArduCopter refuses GUIDED until its EKF origin is set ...
    with pytest.raises(ModeChangeError) as mode_error:
        fc.arm()
    assert (mode_error.value.requested_mode, mode_error.value.observed_mode,
            mode_error.value.result) == ("GUIDED", "STABILIZE", "FAILED")
    # ... and arming until GPS and EKF are good, later still
    while fc.telemetry.position_time_s is None and fc.clock.now() < 60:
        fly_for(fc, 0.5)
    with pytest.raises(CommandRejected) as info:
        fc.arm()
    assert (info.value.command, info.value.result) == ("COMPONENT_ARM_DISARM", "FAILED")
    assert fc.telemetry.mode == "GUIDED" and fc.telemetry.armed is False
