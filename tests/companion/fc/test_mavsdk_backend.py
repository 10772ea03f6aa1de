"""The MAVSDK backend flies the built-in vehicle (PX4 personality) over its real UDP endpoint.

Lockstep: the clock's sleep steps the vehicle, paced to at most 10x real time while MAVSDK
(whose own timers run on the wall clock) works. The vehicle's true pose is the referee.
"""

from __future__ import annotations

import math
import threading
import time

import pytest
from vehicle_flight import TICK_S, assert_direction, fly_for

from companion.clock import LockstepClock, WallClock
from companion.fc import (CommandRejected, FlightController, FlightControllerTimeout,
                          LandedState, NotConnectedError, open_flight_controller, parse_fc_url)
from companion.fc.mavsdk_backend import mavsdk_url
from sitl.vehicle.vehicle import SimulatedVehicle

@pytest.fixture
def make_pair(make_pair):
    """The shared pairs, with the MAVSDK backend."""
    return lambda autopilot="px4", **options: make_pair(autopilot, backend="mavsdk", **options)


@pytest.fixture
def airborne(make_pair):
    """(fc, vehicle) hovering in OFFBOARD at 5 m, yaw 30 degrees, zero velocity streamed."""
    fc, vehicle = make_pair()
    fc.connect(timeout_s=5.0)
    fc.wait_ready(timeout_s=20.0)
    fc.arm()
    fc.takeoff(5.0)
    fc.fly_to(0.0, 0.0, 5.0, math.radians(30.0))
    fc.start_offboard()
    return fc, vehicle


def step_vehicle_only(fc: FlightController, seconds: float) -> None:
    """Advance the vehicle without calling the client (its caller stalled); wall time passes too,
    so MAVSDK's own re-sending and the loop thread's watchdog get to run."""
    end = fc.clock.now() + seconds
    while fc.clock.now() < end:
        fc.clock.sleep(0.02)
        time.sleep(0.004)


def horizontal_speed(vehicle: SimulatedVehicle) -> float:
    return math.hypot(*vehicle.velocity_ned[:2])


def test_url_mapping_to_mavsdk():
    assert mavsdk_url(parse_fc_url("udpin://0.0.0.0:14540")) == "udpin://0.0.0.0:14540"
    assert mavsdk_url(parse_fc_url("udpout://10.0.0.2:14550")) == "udpout://10.0.0.2:14550"
    assert mavsdk_url(parse_fc_url("tcp://127.0.0.1:5760")) == "tcpout://127.0.0.1:5760"
    assert mavsdk_url(parse_fc_url("serial:///dev/ttyACM0:921600")) == \
        "serial:///dev/ttyACM0:921600"


def test_connects_and_reads_telemetry(make_pair):
    fc, vehicle = make_pair()
    assert vehicle.mavlink_local_address is not None and fc.local_port > 0
    with pytest.raises(NotConnectedError):
        fc.arm()
    fc.connect(timeout_s=5.0)
    fc.wait_ready(timeout_s=20.0)
    assert fc.autopilot == "px4"
    tel = fc.telemetry
    estimate = vehicle.estimated_position_ned
    assert math.dist((tel.pose.north_m, tel.pose.east_m), estimate[:2]) < 0.2
    assert abs(tel.pose.yaw_rad - vehicle.pose.yaw_rad) < 0.01
    assert tel.armed is False and tel.mode == vehicle.mode == "POSCTL"
    assert tel.landed_state == LandedState.ON_GROUND and tel.prearm_ok is True
    assert abs(tel.altitude_amsl_m - vehicle.params.home_alt_amsl_m) < 0.5
    assert fc.clock.now() - tel.position_time_s < 0.5  # stamped on the lockstep clock
    assert tel.boot_time_s == pytest.approx(vehicle.time_s, abs=0.5)


def test_connect_without_an_autopilot_times_out_in_one_line():
    clock = LockstepClock(lambda dt: None, tick_s=TICK_S)
    fc = open_flight_controller("udpin://127.0.0.1:0", clock, backend="mavsdk")
    try:
        with pytest.raises(FlightControllerTimeout, match="no autopilot HEARTBEAT on udpin://"):
            fc.connect(timeout_s=1.0)
        assert clock.now() == pytest.approx(1.0, abs=0.1)
    finally:
        fc.close()


def test_refused_arm_raises_with_the_result_name(make_pair):
    fc, vehicle = make_pair()
    fc.connect(timeout_s=5.0)  # about 4 s before the vehicle is ready to arm, as PX4 is
    with pytest.raises(CommandRejected) as refused:
        fc.arm(timeout_s=0.0)  # no retries
    assert refused.value.command == "COMPONENT_ARM_DISARM" and refused.value.command_id == 400
    assert refused.value.result == "COMMAND_DENIED" and "COMMAND_DENIED" in str(refused.value)
    assert not vehicle.armed


def test_arm_retries_while_the_autopilot_is_still_initialising(make_pair):
    fc, vehicle = make_pair()
    fc.connect(timeout_s=5.0)
    booted = vehicle.time_s
    fc.arm()  # refused for about 4 s after boot, then accepted
    assert vehicle.armed and fc.telemetry.armed
    assert vehicle.time_s >= vehicle.params.arm_ready_after_s > booted


def test_arm_takeoff_fly_to_and_land(make_pair):
    fc, vehicle = make_pair()
    fc.connect(timeout_s=5.0)
    fc.wait_ready(timeout_s=20.0)
    fc.arm()
    assert vehicle.armed and fc.telemetry.armed
    fc.takeoff(6.0)  # above PX4's own takeoff altitude (2.5 m): the client climbs the rest
    assert vehicle.pose.altitude_m == pytest.approx(6.0, abs=0.4)
    assert vehicle.mode == fc.telemetry.mode == "AUTO.LOITER"
    fc.fly_to(2.0, -1.0, 6.0, math.radians(-60.0))
    estimate = vehicle.estimated_position_ned  # PX4 flies to where its estimator says
    assert math.dist(estimate, (2.0, -1.0, -6.0)) < 0.4
    assert abs(math.remainder(vehicle.pose.yaw_rad - math.radians(-60.0), 2 * math.pi)) < 0.06
    assert vehicle.mode == "AUTO.LOITER"
    fc.land()
    assert vehicle.mode == "AUTO.LAND"
    fc.wait_landed(timeout_s=30.0)
    assert not vehicle.armed and vehicle.pose.altitude_m < 0.05


def test_body_velocity_and_yaw_rate_move_the_vehicle_the_right_way(airborne):
    fc, vehicle = airborne
    assert vehicle.mode == fc.telemetry.mode == "OFFBOARD"
    yaw = vehicle.pose.yaw_rad
    start = vehicle.pose.position_ned[:2].copy()
    fly_for(fc, 2.0, (1.5, 0.0, 0.0, 0.0))            # forward: along the heading
    assert_direction(vehicle.pose.position_ned[:2] - start, yaw)
    fly_for(fc, 1.5, (0.0, 0.0, 0.0, 0.0))            # stop, so momentum does not skew the next
    start = vehicle.pose.position_ned[:2].copy()
    fly_for(fc, 2.0, (0.0, 1.5, 0.0, 0.0))            # right: heading + 90 degrees
    assert_direction(vehicle.pose.position_ned[:2] - start, yaw + math.pi / 2)
    altitude = vehicle.pose.altitude_m
    fly_for(fc, 2.0, (0.0, 0.0, 0.5, 0.0))            # down is down
    assert vehicle.pose.altitude_m < altitude - 0.5
    yaw = vehicle.pose.yaw_rad
    fly_for(fc, 2.0, (0.0, 0.0, 0.0, math.radians(30.0)))  # clockwise seen from above
    turned = math.degrees(math.remainder(vehicle.pose.yaw_rad - yaw, 2 * math.pi))
    assert 35.0 < turned < 70.0


def test_an_unrenewed_setpoint_is_zeroed_even_if_the_caller_stalls(airborne):
    """MAVSDK re-sends the last setpoint forever; the loop thread's watchdog zeroes it."""
    fc, vehicle = airborne
    fc.send_velocity_body(2.0, 0.0, 0.0, 0.0)
    step_vehicle_only(fc, 1.0)
    assert horizontal_speed(vehicle) > 1.0  # MAVSDK kept the setpoint alive meanwhile
    step_vehicle_only(fc, 3.0)
    assert horizontal_speed(vehicle) < 0.3
    assert vehicle.mode == "OFFBOARD"  # stopped by a zero setpoint, not by PX4's offboard loss


def test_hold_stops_mavsdk_resending(airborne):
    fc, vehicle = airborne
    fly_for(fc, 0.5, (1.0, 0.0, 0.0, 0.0))
    fc.hold()
    assert vehicle.mode == "AUTO.LOITER"
    held_at = fc.clock.now()
    step_vehicle_only(fc, 2.0)
    last_setpoint = vehicle.commander.target.received_s
    assert last_setpoint < vehicle.time_s - 1.5, (
        f"setpoints still arriving {vehicle.time_s - last_setpoint:.2f} s ago, held at {held_at}")
    with pytest.raises(Exception, match="start_offboard"):
        fc.send_velocity_body(1.0, 0.0, 0.0, 0.0)


def test_land_from_offboard_leaves_only_zero_setpoints_behind(airborne):
    """Offboard.stop would switch to Hold, so land() zeroes what MAVSDK keeps re-sending."""
    fc, vehicle = airborne
    fly_for(fc, 0.5, (1.5, 0.0, 0.0, 0.0))
    fc.land()
    assert vehicle.mode == "AUTO.LAND"
    altitude = vehicle.pose.altitude_m
    step_vehicle_only(fc, 1.0)
    target = vehicle.commander.target
    assert target.received_s > vehicle.time_s - 0.5  # MAVSDK is still re-sending ...
    # ... but zeros, not the 1.5 m/s of before, plus the client's velocity-bias correction
    # (fc/bias.py), which the deceleration's telemetry jitter in real time lifted to 0.11 m/s
    # in 3 of about 10 runs here (a 0.05 bound failed them)
    assert max(map(abs, target.vel)) < 0.25 and target.yaw_rate == 0.0
    assert vehicle.pose.altitude_m < altitude - 0.3 and vehicle.mode == "AUTO.LAND"


def test_an_exception_in_a_with_block_leaves_the_vehicle_holding(airborne):
    fc, vehicle = airborne
    with pytest.raises(RuntimeError):
        with fc:
            fly_for(fc, 0.5, (1.5, 0.0, 0.0, 0.0))
            raise RuntimeError("the session crashed")
    assert vehicle.mode == "AUTO.LOITER" and vehicle.armed
    with pytest.raises(NotConnectedError):
        fc.poll()


def test_ardupilot_flies_guided_and_holds_on_a_position_target(make_pair):
    fc, vehicle = make_pair("ardupilot")
    fc.connect(timeout_s=5.0)
    assert fc.autopilot == "ardupilot"
    fc.wait_ready(timeout_s=60.0)  # ArduCopter: ready about 40 s after boot, streams on request
    assert fc.telemetry.mode == vehicle.mode == "STABILIZE" and fc.telemetry.prearm_ok
    fc.arm()
    fc.takeoff(5.0)  # MAVSDK's own takeoff (2 m, GUIDED), the rest by a position target
    assert vehicle.pose.altitude_m == pytest.approx(5.0, abs=0.4)
    fc.fly_to(0.0, 0.0, 5.0, math.radians(-90.0))
    assert vehicle.mode == fc.telemetry.mode == "GUIDED"
    fc.start_offboard()
    start = vehicle.pose.position_ned[:2].copy()
    fly_for(fc, 2.0, (1.5, 0.0, 0.0, 0.0))
    assert_direction(vehicle.pose.position_ned[:2] - start, math.radians(-90.0))
    fc.hold()
    step_vehicle_only(fc, 3.0)  # only MAVSDK re-sends now: the place, not the velocity
    assert horizontal_speed(vehicle) < 0.3 and vehicle.mode == "GUIDED"
    fc.land()
    assert vehicle.mode == "LAND"
    fc.wait_landed(timeout_s=30.0)
    assert not vehicle.armed and vehicle.pose.altitude_m < 0.05


def test_real_time_against_a_free_running_vehicle():
    """The wall-clock path: the vehicle runs in its own thread at a SITL-like speed factor."""
    speed = 4.0
    clock = WallClock(speed)
    fc = open_flight_controller("udpin://127.0.0.1:0", clock, backend="mavsdk")
    vehicle = SimulatedVehicle(mavlink_url=f"udpout:127.0.0.1:{fc.local_port}", seed=4)
    stop = threading.Event()
    runner = threading.Thread(target=vehicle.run_realtime, args=(speed, stop), daemon=True)
    runner.start()
    try:
        fc.connect(timeout_s=5.0)
        fc.wait_ready(timeout_s=20.0)
        fc.arm()
        fc.takeoff(4.0)
        assert vehicle.pose.altitude_m == pytest.approx(4.0, abs=0.4)
        fc.start_offboard()
        fly_for(fc, 1.0, (1.0, 0.0, 0.0, 0.0))
        assert vehicle.mode == "OFFBOARD" and horizontal_speed(vehicle) > 0.5
        fc.land()
        fc.wait_landed(timeout_s=30.0)
        assert not vehicle.armed and vehicle.pose.altitude_m < 0.05
    finally:
        fc.close()
        stop.set()
        runner.join(2.0)
        vehicle.close()


@pytest.mark.slow
def test_a_whole_landing_through_the_session_on_mavsdk():
    from companion.campaign.starts import StartPose
    from companion.rig import RigConfig
    from companion.session import fly_trial

    seen = []
    result = fly_trial(RigConfig(fc_backend="mavsdk"), StartPose.parse("2,-1,6,30"), seed=3,
                       on_rig=seen.append)
    assert type(seen[0].fc).__name__ == "MavsdkFlightController"
    assert result.outcome == "success", result.reason
    # the DUT closes the loop on the camera down to H_L; the autopilot's land (which drifts,
    # as PX4's estimator does) does the rest
    assert abs(result.error_x_m) < 0.6 and abs(result.error_y_m) < 0.6
    assert abs(result.error_theta_rad) < 0.05
    assert result.setpoints > 50 and result.watchdog_trips == 0
    vehicle = seen[0].vehicle
    assert not vehicle.armed and vehicle.landed
