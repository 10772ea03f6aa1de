"""End to end: the client flies the built-in vehicle over its real MAVLink UDP endpoint in lockstep.

The vehicle's true pose (``vehicle.pose``) is the referee; the client only sees telemetry.
"""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest
from vehicle_flight import TICK_S, assert_direction, fly_for

from companion.clock import LockstepClock
from companion.fc import (CommandRejected, FlightController, ModeChangeError,
                          open_flight_controller)
from sitl.vehicle.vehicle import SimulatedVehicle


@pytest.fixture(params=["px4", "ardupilot"])
def pair(request, make_pair):
    return (request.param, *make_pair(request.param))


def horizontal_move(vehicle, fc: FlightController, seconds: float,
                    setpoint: tuple[float, float, float, float]) -> np.ndarray:
    start = vehicle.pose.position_ned[:2].copy()
    fly_for(fc, seconds, setpoint)
    return vehicle.pose.position_ned[:2] - start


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
    # the autopilot flies its estimate there; the truth is off by the estimator's drift
    assert fc.telemetry.pose.position_ned == pytest.approx([2.0, -1.0, -4.0], abs=0.35)
    assert vehicle.pose.position_ned == pytest.approx([2.0, -1.0, -4.0], abs=1.5)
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
            fc.arm(timeout_s=0.0)  # no retries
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


def test_arm_retries_a_temporary_refusal_until_it_is_accepted(pair) -> None:
    autopilot, fc, vehicle = pair
    if autopilot != "px4":
        pytest.skip("ArduCopter refuses with FAILED until ready: wait_ready() covers that")
    fc.connect(timeout_s=10)
    booted = vehicle.time_s
    fc.arm()  # TEMPORARILY_REJECTED for about 4 s after boot, then ACCEPTED
    assert vehicle.armed and fc.telemetry.armed
    assert vehicle.time_s >= vehicle.params.arm_ready_after_s > booted


def test_arm_gives_up_at_its_deadline_and_says_so(pair) -> None:
    autopilot, fc, vehicle = pair
    if autopilot != "px4":
        pytest.skip("PX4's temporary refusal")
    fc.connect(timeout_s=10)
    started = fc.clock.now()
    with pytest.raises(CommandRejected) as info:
        fc.arm(timeout_s=1.5)
    assert info.value.result == "TEMPORARILY_REJECTED" and "tries" in str(info.value)
    assert 1.0 <= fc.clock.now() - started < 3.0 and not vehicle.armed


def airborne_in_offboard(fc: FlightController) -> None:
    fc.connect(timeout_s=10)
    fc.wait_ready(timeout_s=90)
    fc.arm()
    fc.takeoff(2.5)
    fc.start_offboard()


def test_a_setpoint_nobody_renews_is_not_replayed(pair) -> None:
    _, fc, vehicle = pair
    airborne_in_offboard(fc)
    start = vehicle.pose.position_ned.copy()
    fc.send_velocity_body(2.0, 0.0, 0.0, 0.0)  # then the DUT goes quiet; polling goes on
    fly_for(fc, 5.0)
    travelled = np.linalg.norm(vehicle.pose.position_ned[:2] - start[:2])
    assert 0.3 < travelled < 4.0  # up to 1 s of setpoint_timeout at 2 m/s (from rest), not 10 m
    assert np.linalg.norm(fc.telemetry.velocity_ned_m_s) < 0.2


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
@pytest.mark.parametrize("action, mode", [("hold", {"px4": "AUTO.LOITER", "ardupilot": "GUIDED"}),
                                          ("land", {"px4": "AUTO.LAND", "ardupilot": "LAND"})])
def test_fail_safe_inside_a_with_block(autopilot: str, action: str, mode: dict,
                                       make_pair) -> None:
    fc, vehicle = make_pair(autopilot, fail_safe_action=action)
    with pytest.raises(RuntimeError, match="session bug"):
        with fc:
            airborne_in_offboard(fc)
            fly_for(fc, 1.0, (1.5, 0.5, 0.0, 0.3))
            raise RuntimeError("session bug")
    assert fc.telemetry.mode == mode[autopilot]
    # the link is closed now; the vehicle carries on alone and must not fly away
    where = vehicle.pose.position_ned.copy()
    for _ in range(500):
        vehicle.advance(TICK_S)
    assert np.linalg.norm(vehicle.pose.position_ned[:2] - where[:2]) < 1.5
    if action == "land":
        for _ in range(1500):
            vehicle.advance(TICK_S)
        assert vehicle.pose.altitude_m == pytest.approx(0.0, abs=0.15)


def test_udpout_to_a_listening_vehicle() -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    vehicle = SimulatedVehicle(autopilot="px4", mavlink_url=f"udpin:127.0.0.1:{port}", seed=1)
    vehicle.open()
    fc = open_flight_controller(f"udpout://127.0.0.1:{port}",
                                LockstepClock(vehicle.advance, tick_s=TICK_S))
    try:
        fc.connect(timeout_s=5)  # our HEARTBEAT makes the vehicle answer
        fc.wait_ready(timeout_s=30)
        fc.arm()
        assert fc.telemetry.armed and fc.local_port
    finally:
        fc.close()
        vehicle.close()
