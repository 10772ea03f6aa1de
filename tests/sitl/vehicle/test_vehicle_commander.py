"""Flight logic in-process (no link): personalities' timings, land speed schedule, parameters."""

from __future__ import annotations

import pytest

from sitl.vehicle import SimulatedVehicle, VehicleParams
from sitl.vehicle.commander import Result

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
