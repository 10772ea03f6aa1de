"""Flight logic in-process (no link): personalities' timings, land speed schedule, parameters."""

from __future__ import annotations

from dataclasses import replace
from itertools import pairwise

import pytest

from sitl.vehicle import SimulatedVehicle, VehicleParams
from sitl.vehicle.commander import Result
from sitl.vehicle.setpoints import FRAME_LOCAL_NED, resolve_target

VELOCITY_ONLY = 0b0000_1101_1100_0111  # vx, vy, vz; no position, acceleration, yaw or rate

CALM = VehicleParams(velocity_drift_sigma_mps=0.0)


def test_ardupilot_defaults_wait_for_ekf_origin_and_gps_before_guided_and_arming():
    v = SimulatedVehicle(CALM, autopilot="ardupilot", mavlink_url=None)
    c = v.commander
    assert c.mode == "STABILIZE" and not c.position_valid(v.time_s)
    v.advance(19.9)
    assert c.set_mode(v.time_s, "GUIDED") is Result.FAILED
    v.advance(0.2)
    assert c.set_mode(v.time_s, "GUIDED") is Result.ACCEPTED
    assert c.arm(v.time_s) is Result.FAILED
    v.advance(20.0)
    assert c.arm(v.time_s) is Result.ACCEPTED
    assert c.takeoff(v.time_s, 0.0, None) is Result.FAILED
    assert c.takeoff(v.time_s, 2.0, None) is Result.ACCEPTED
    v.advance(5.0)
    assert c.mode == "GUIDED" and abs(v.pose.altitude_m - 2.0) < 0.15


def descent_speed_at(v: SimulatedVehicle, altitude_m: float) -> float:
    while v.pose.altitude_m > altitude_m:
        v.advance(0.05)
    return v.velocity_ned[2]


def test_px4_land_speed_schedule_over_altitude():
    v = SimulatedVehicle(CALM, mavlink_url=None)
    c = v.commander
    v.advance(4.0)
    c.arm(v.time_s)
    c.takeoff(v.time_s, 18.0, None)
    v.advance(16.0)
    assert c.mode == "AUTO.LOITER"
    c.land(v.time_s)
    par = v.params
    assert abs(descent_speed_at(v, 11.0) - par.z_vel_max_down_mps) < 0.05   # above ALT1
    midway = (par.z_vel_max_down_mps + par.land_speed_mps) / 2
    assert abs(descent_speed_at(v, 7.5) - midway) < 0.1                    # interpolated
    assert abs(descent_speed_at(v, 3.0) - par.land_speed_mps) < 0.05        # below ALT2
    while v.armed:
        v.advance(0.1)
    assert v.touchdown_speed_mps < par.land_speed_mps + 0.1


def test_parameters_change_flight_behaviour_and_bad_ones_are_refused():
    v = SimulatedVehicle(CALM, mavlink_url=None)
    assert v.get_param("MPC_TILTMAX_AIR") == pytest.approx(45.0)
    assert v.set_param("MIS_TAKEOFF_ALT", 3.5) == pytest.approx(3.5)
    v.advance(4.0)
    v.commander.arm(v.time_s)
    v.commander.takeoff(v.time_s, None, None)  # NaN altitude: MIS_TAKEOFF_ALT
    v.advance(6.0)
    assert abs(v.pose.altitude_m - 3.5) < 0.15
    with pytest.raises(KeyError):
        v.set_param("GUID_TIMEOUT", 1.0)  # ArduPilot's, not PX4's
    with pytest.raises(ValueError):
        v.set_param("MPC_LAND_SPEED", -0.5)
    assert v.get_param("MPC_LAND_SPEED") == pytest.approx(0.7)
    ap = SimulatedVehicle(CALM, autopilot="ardupilot", mavlink_url=None)
    assert ap.set_param("LAND_SPEED", 30.0) == pytest.approx(30.0)  # cm/s
    assert ap.params.ardupilot_land_speed_mps == pytest.approx(0.3)


def test_vehicle_params_reject_impossible_airframes():
    with pytest.raises(ValueError, match="thrust_to_weight"):
        VehicleParams(thrust_to_weight=0.9)
    with pytest.raises(ValueError, match="mass_kg"):
        VehicleParams(mass_kg=0.0)
    with pytest.raises(ValueError, match="wind"):
        VehicleParams(wind_ned_mps=(1.0, float("nan"), 0.0))


def guided_hover(guided_options: float = 0.0) -> SimulatedVehicle:
    params = replace(VehicleParams.for_autopilot("ardupilot"), velocity_drift_sigma_mps=0.0,
                     ardupilot_arm_ready_after_s=1.0, ardupilot_ekf_origin_after_s=0.5,
                     ardupilot_guided_options=guided_options)
    v = SimulatedVehicle(params, autopilot="ardupilot", mavlink_url=None)
    v.advance(1.5)
    c = v.commander
    assert c.set_mode(v.time_s, "GUIDED") is Result.ACCEPTED
    assert c.arm(v.time_s) is Result.ACCEPTED
    assert c.takeoff(v.time_s, 5.0, None) is Result.ACCEPTED
    v.advance(12.0)
    return v


def fly_guided_velocity(v: SimulatedVehicle, seconds: float, north_m_s: float,
                        on_tick=None) -> None:
    for _ in range(round(seconds / 0.05)):
        target = resolve_target(FRAME_LOCAL_NED, VELOCITY_ONLY, (0, 0, 0), (north_m_s, 0, 0),
                                0.0, 0.0, v.estimated_position_ned, v.attitude_euler[2],
                                v.time_s)
        v.commander.set_target(target)
        v.advance(0.05)
        if on_tick:
            on_tick(v)


def pushed_offset(guided_options: float) -> float:
    """Where a hovering vehicle ends, told to hold still, after a 5 s gust of 8 m/s."""
    v = guided_hover(guided_options)
    start = v.pose.north_m
    fly_guided_velocity(v, 2.0, 0.0)
    v.params = replace(v.params, wind_ned_mps=(8.0, 0.0, 0.0))  # the physics reads it each step
    fly_guided_velocity(v, 5.0, 0.0)
    v.params = replace(v.params, wind_ned_mps=(0.0, 0.0, 0.0))
    fly_guided_velocity(v, 8.0, 0.0)
    return v.pose.north_m - start


def test_ardupilot_guided_velocity_holds_its_path_unless_guid_options_bit_4():
    """ArduCopter's GUIDED velocity control also holds the path the targets trace: pushed off
    it, the vehicle comes back; with GUID_OPTIONS bit 4 ("Do not stabilize PositionXY") it
    stops where the push left it (PX4's offboard velocity control does the same)."""
    assert abs(pushed_offset(0.0)) < 0.1
    assert pushed_offset(16.0) > 0.2


def test_ardupilot_shapes_a_velocity_step_within_wpnav_accel():
    v = guided_hover()
    speeds = []
    fly_guided_velocity(v, 5.0, 1.0, on_tick=lambda v: speeds.append(v.velocity_ned[0]))
    accel = max(b - a for a, b in pairwise(speeds)) / 0.05
    assert accel <= v.params.ardupilot_guided_accel_mps2 + 0.3
    assert speeds[-1] == pytest.approx(1.0, abs=0.06)
    start = v.pose.north_m
    fly_guided_velocity(v, 4.0, 0.0)
    # stopped on the path: the shaped deceleration's distance, no catch-up run beyond it
    assert 0.3 < v.pose.north_m - start < 1.0


def test_ardupilot_s_velocity_estimate_is_off_its_position_yet_guided_holds_its_place():
    """Real ArduCopter SITL's velocity estimate is off its own position's rate by a steady
    -0.016 m/s north, +0.014 east (docs/real_autopilots.md); its GUIDED velocity control flies
    a path on the position estimate, so told to hold still it stays where it is."""
    v = guided_hover()
    start = v.pose
    positions, offsets = [], []

    def sample(s: SimulatedVehicle) -> None:
        offsets.append([e - t for e, t in zip(s.estimated_velocity_ned, s.velocity_ned)])
        positions.append(list(s.estimated_position_ned))

    fly_guided_velocity(v, 10.0, 0.0, on_tick=sample)
    mean_offset = [sum(o[i] for o in offsets) / len(offsets) for i in range(2)]
    assert mean_offset == pytest.approx([-0.016, 0.014], abs=0.002)
    position_rate = [(positions[-1][i] - positions[0][i]) / (0.05 * (len(positions) - 1))
                     for i in range(2)]
    assert position_rate == pytest.approx([0.0, 0.0], abs=0.003)
    assert abs(v.pose.north_m - start.north_m) < 0.03 and abs(v.pose.east_m - start.east_m) < 0.03
