"""Closed-loop flight with PX4's limits, driven through the commander (no MAVLink link)."""

from __future__ import annotations

import math

import pytest

from sitl.pose import Pose
from sitl.vehicle import SimulatedVehicle, VehicleParams
from sitl.vehicle.params import PX4_SIH_DRIFT_MPS
from sitl.vehicle.setpoints import FRAME_BODY_NED, FRAME_LOCAL_NED, resolve_target

VELOCITY_AND_YAW_RATE = 0b0000_0101_1100_0111
NO_DRIFT = dict(velocity_drift_sigma_mps=0.0)


def hovering(params: VehicleParams | None = None, altitude_m: float = 10.0,
             home: Pose | None = None, seed: int = 0) -> SimulatedVehicle:
    v = SimulatedVehicle(params or VehicleParams(**NO_DRIFT), mavlink_url=None, seed=seed,
                         home=home)
    v.advance(4.0)
    assert v.commander.arm(v.time_s).value == "accepted"
    v.commander.takeoff(v.time_s, altitude_m, None)
    while v.mode != "AUTO.LOITER":
        v.advance(0.1)
        assert v.time_s < 30
    v.advance(2.0)
    return v


def fly_velocity(v: SimulatedVehicle, seconds: float, vel: tuple[float, float, float],
                 yaw_rate: float = 0.0, frame: int = FRAME_LOCAL_NED, tick_s: float = 0.05,
                 on_tick=None) -> None:
    for _ in range(round(seconds / tick_s)):
        target = resolve_target(frame, VELOCITY_AND_YAW_RATE, (0, 0, 0), vel, 0.0, yaw_rate,
                                v.estimated_position_ned, v.attitude_euler[2], v.time_s)
        v.commander.set_target(target)
        if v.mode != "OFFBOARD":
            v.commander.set_mode(v.time_s, "OFFBOARD")
        v.advance(tick_s)
        if on_tick:
            on_tick(v)


def test_takeoff_climbs_at_mpc_tko_speed_to_the_target_and_holds():
    v = SimulatedVehicle(VehicleParams(**NO_DRIFT), mavlink_url=None)
    v.advance(4.0)
    v.commander.arm(v.time_s)
    v.commander.takeoff(v.time_s, 6.0, None)
    climb = []
    for _ in range(30):
        v.advance(0.1)
        climb.append(-v.velocity_ned[2])
    assert max(climb) <= v.params.takeoff_speed_mps + 0.15  # PI overshoot, no more
    assert abs(sum(climb[10:]) / 20 - v.params.takeoff_speed_mps) < 0.1
    v.advance(8.0)
    assert v.mode == "AUTO.LOITER" and abs(v.pose.altitude_m - 6.0) < 0.1


def test_forward_acceleration_pitches_the_nose_down_then_levels_out():
    v = hovering()
    pitches = []
    fly_velocity(v, 6.0, (5.0, 0.0, 0.0), on_tick=lambda s: pitches.append(s.pose.pitch_rad))
    assert min(pitches[:20]) < math.radians(-10)  # the body-fixed camera tilts forward
    assert abs(v.velocity_ned[0] - 5.0) < 0.3 and abs(v.pose.pitch_rad) < math.radians(6)


def test_px4_limits_tilt_horizontal_and_vertical_speed_and_yaw_rate():
    v = hovering(altitude_m=30.0)
    par = v.params
    worst = {"tilt": 0.0, "speed": 0.0, "yaw_rate": 0.0}

    def watch(s: SimulatedVehicle) -> None:
        p = s.pose
        worst["tilt"] = max(worst["tilt"], math.acos(math.cos(p.roll_rad) * math.cos(p.pitch_rad)))
        worst["speed"] = max(worst["speed"], math.hypot(*s.velocity_ned[:2]))
        worst["yaw_rate"] = max(worst["yaw_rate"], abs(s.body_rates[2]))

    fly_velocity(v, 8.0, (30.0, 0.0, 0.0), yaw_rate=math.radians(400), on_tick=watch)
    assert worst["tilt"] < par.tilt_max_rad + math.radians(3)
    assert worst["speed"] < par.xy_vel_max_mps + 0.3 and worst["speed"] > par.xy_vel_max_mps - 1
    assert par.yaw_rate_max_rad_s - 0.3 < worst["yaw_rate"] < par.yaw_rate_max_rad_s + 0.2
    fly_velocity(v, 3.0, (0.0, 0.0, -10.0))
    assert abs(-v.velocity_ned[2] - par.z_vel_max_up_mps) < 0.15
    fly_velocity(v, 3.0, (0.0, 0.0, 10.0))
    assert abs(v.velocity_ned[2] - par.z_vel_max_down_mps) < 0.15


def test_body_frame_velocity_is_rotated_by_yaw_only():
    v = hovering(home=Pose(yaw_rad=math.radians(90)))  # facing east
    fly_velocity(v, 5.0, (3.0, 0.0, 0.0), frame=FRAME_BODY_NED)
    vn, ve, vd = v.velocity_ned
    assert abs(ve - 3.0) < 0.2 and abs(vn) < 0.2 and abs(vd) < 0.1


def test_steady_wind_is_rejected_by_leaning_into_it():
    v = hovering(VehicleParams(wind_ned_mps=(0.0, 5.0, 0.0), **NO_DRIFT))
    fly_velocity(v, 10.0, (0.0, 0.0, 0.0))
    assert math.hypot(*v.velocity_ned[:2]) < 0.1
    assert v.pose.roll_rad < math.radians(-1)  # wind from the west: lean left, into it


@pytest.mark.parametrize("seed", [1, 2])
def test_gusts_and_drift_are_seeded(seed):
    params = VehicleParams(gust_sigma_mps=1.5)
    a, b = hovering(params, seed=seed), hovering(params, seed=seed)
    other = hovering(params, seed=seed + 10)
    assert a.pose == b.pose
    assert a.pose != other.pose


def test_estimator_drift_moves_the_vehicle_under_zero_velocity_commands():
    drifts = []
    for seed in range(3):
        v = hovering(VehicleParams(velocity_drift_sigma_mps=PX4_SIH_DRIFT_MPS), seed=seed)
        start = v.pose
        fly_velocity(v, 10.0, (0.0, 0.0, 0.0))
        drifts.append(math.hypot(v.pose.north_m - start.north_m, v.pose.east_m - start.east_m))
    # DESIGN: PX4 drifts 0.5-1.5 m over seconds; the SIH preset is a random process of that size.
    assert 0.2 < max(drifts) < 3.0


def test_default_drift_is_smaller_but_not_zero():
    v = hovering(VehicleParams(), seed=0)
    start = v.pose
    fly_velocity(v, 10.0, (0.0, 0.0, 0.0))
    drift = math.hypot(v.pose.north_m - start.north_m, v.pose.east_m - start.east_m)
    assert 0.005 < drift < 0.5


def test_reset_puts_the_vehicle_back_on_the_ground_disarmed_at_the_new_home():
    v = hovering()
    t = v.time_s
    v.reset(Pose(north_m=3.0, east_m=-2.0, yaw_rad=1.0))
    assert not v.armed and v.landed and v.mode == "POSCTL"
    assert v.time_s == t  # a reposition, not a reboot: time runs on
    assert v.pose == Pose(3.0, -2.0, 0.0, 0.0, 0.0, 1.0)
    v.advance(1.0)
    assert v.estimated_position_ned == [3.0, -2.0, 0.0]  # local frame = world frame (pad)
    assert v.home == Pose(3.0, -2.0, 0.0, 0.0, 0.0, 1.0)
    assert v.commander.arm(v.time_s).value == "accepted"  # pre-arm checks passed long ago


def test_offboard_velocity_steps_are_unsmoothed_but_hold_brakes_at_mpc_acc_hor():
    v = hovering()
    par = v.params
    speeds = []
    fly_velocity(v, 1.0, (8.0, 0.0, 0.0), on_tick=lambda s: speeds.append(s.velocity_ned[0]))
    assert speeds[-1] > 1.5 * par.acc_hor_max_mps2  # offboard: no acceleration ramp, as PX4
    fly_velocity(v, 4.0, (8.0, 0.0, 0.0))
    assert v.commander.set_mode(v.time_s, "AUTO.LOITER").value == "accepted"
    speeds, tilts = [], []
    for _ in range(20):
        v.advance(0.1)
        speeds.append(v.velocity_ned[0])
        tilts.append(abs(v.pose.pitch_rad))
    decel = speeds[9] - speeds[19]  # the second second: the loop follows the ramp by then
    assert abs(decel - par.acc_hor_max_mps2) < 0.5
    assert max(tilts) < math.radians(25)
    v.advance(5.0)
    assert math.hypot(*v.velocity_ned[:2]) < 0.2


# -- the personalities fitted to the real SITLs (docs/fidelity.md) ---------------------------

def test_each_personality_gets_its_fitted_response_and_the_default_estimator():
    px4 = VehicleParams.for_autopilot("px4")
    assert (px4.mass_kg, px4.drag_linear_ns_per_m, px4.setpoint_delay_s) == (1.0, 1.0, 0.1)
    assert px4.velocity_drift_sigma_mps == VehicleParams().velocity_drift_sigma_mps
    ardupilot = VehicleParams.for_autopilot("ardupilot")
    assert (ardupilot.setpoint_delay_s, ardupilot.ardupilot_path_gain) == (0.12, 2.0)
    sih = VehicleParams.for_autopilot("px4", "px4-sih")
    assert (sih.velocity_drift_sigma_mps, sih.vertical_velocity_drift_sigma_mps) == (0.22, 0.21)
    with pytest.raises(ValueError, match="estimator"):
        VehicleParams.for_autopilot("px4", "perfect")


def test_a_setpoint_takes_effect_after_the_autopilots_dead_time():
    v = hovering(VehicleParams(**NO_DRIFT, setpoint_delay_s=0.2))
    fly_velocity(v, 0.15, (2.0, 0.0, 0.0))      # received, not acted on yet
    assert abs(v.velocity_ned[0]) < 0.05
    fly_velocity(v, 0.5, (2.0, 0.0, 0.0))
    assert v.velocity_ned[0] > 0.3


def test_px4_crawls_the_last_metre_down_with_a_rangefinder():
    v = hovering(VehicleParams(**NO_DRIFT), altitude_m=3.0)
    v.commander.land(v.time_s)
    speeds = {}
    while not v.landed and v.time_s < 60:
        v.advance(0.1)
        speeds.setdefault(round(v.pose.altitude_m * 2) / 2, v.velocity_ned[2])
    assert speeds[2.0] > 0.5                   # MPC_LAND_SPEED above MPC_LAND_ALT3 ...
    assert speeds[0.5] == pytest.approx(v.params.land_crawl_speed_mps, abs=0.1)  # MPC_LAND_CRWL


def test_a_biased_velocity_estimate_does_not_stop_a_hold_from_latching():
    """PX4 SIH's velocity estimate can read 0.3-0.6 m/s while the vehicle hovers: a hold must
    still lock its position once braking is over, or it drifts with the estimate's error."""
    params = VehicleParams.for_autopilot("px4", "px4-sih")
    v = hovering(params, seed=4)
    v.commander.land(v.time_s)
    start = v.pose.position_ned.copy()
    v.advance(8.0)  # still descending from 10 m
    moved = math.hypot(*(v.pose.position_ned[:2] - start[:2]))
    assert not v.landed and moved < 0.6  # held (about error / MPC_XY_P off), not drifting on
