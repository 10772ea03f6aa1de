"""Ground truth from a SITL (HIL_STATE_QUATERNION, SIM_STATE): parsing, the built-in vehicle
over its real link with both backends, and the fallback to the estimate when none comes."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink
from vehicle_flight import fly_for

from companion.fc.ground_truth import GroundTruth, ground_truth_from
from companion.world_pose import ESTIMATE, GROUND_TRUTH, WorldPose
from sitl.geo import GeoPoint, geo_from_ned, ned_from_geo

ORIGIN = GeoPoint(47.397742, 8.545594, 488.0)


@given(st.floats(-500, 500), st.floats(-500, 500), st.floats(-100, 100),
       st.floats(-80, 80), st.floats(-179, 179))
def test_geo_and_ned_are_inverse(north: float, east: float, down: float, lat: float,
                                 lon: float) -> None:
    origin = GeoPoint(lat, lon, 100.0)
    back = ned_from_geo(geo_from_ned(north, east, down, origin), origin)
    assert back == pytest.approx((north, east, down), abs=1e-6)


def test_one_metre_north_and_east_in_degrees() -> None:
    point = geo_from_ned(1.0, 1.0, -2.0, ORIGIN)
    assert (point.lat_deg - ORIGIN.lat_deg) * 111_195 == pytest.approx(1.0, rel=1e-3)
    assert (point.lon_deg - ORIGIN.lon_deg) * 111_195 * math.cos(math.radians(47.4)) == \
        pytest.approx(1.0, rel=1e-3)
    assert point.alt_amsl_m == 490.0


def _hil_fields(**changes) -> dict:
    half = math.radians(90.0) / 2  # facing east
    fields = {"attitude_quaternion": [math.cos(half), 0.0, 0.0, math.sin(half)],
              "rollspeed": 0.0, "pitchspeed": 0.0, "yawspeed": 0.5,
              "lat": 473977420, "lon": 85455940, "alt": 493000,
              "vx": 100, "vy": -50, "vz": 0}
    return fields | changes


def test_hil_state_quaternion_is_read_in_its_units() -> None:
    truth = ground_truth_from("HIL_STATE_QUATERNION", _hil_fields(), now_s=7.0)
    assert truth.position == GeoPoint(47.397742, 8.545594, 493.0)
    assert truth.yaw_rad == pytest.approx(math.pi / 2) and truth.roll_rad == pytest.approx(0.0)
    assert truth.velocity_ned_m_s == (1.0, -0.5, 0.0) and truth.time_s == 7.0
    pose = truth.pose(ORIGIN, now_s=7.0)
    assert (pose.north_m, pose.east_m, pose.altitude_m) == pytest.approx((0.0, 0.0, 5.0),
                                                                         abs=1e-6)


def test_sim_state_prefers_its_integer_position_and_takes_old_float_degrees() -> None:
    fields = {"q1": 1.0, "q2": 0.0, "q3": 0.0, "q4": 0.0, "xgyro": 0.0, "ygyro": 0.0,
              "zgyro": 0.0, "lat": 47.5, "lon": 8.5, "alt": 490.0, "vn": 0.0, "ve": 2.0,
              "vd": 0.0, "lat_int": 473977420, "lon_int": 85455940}
    assert ground_truth_from("SIM_STATE", fields, 0.0).position == GeoPoint(47.397742,
                                                                           8.545594, 490.0)
    old = fields | {"lat_int": 0, "lon_int": 0}
    assert ground_truth_from("SIM_STATE", old, 0.0).position == GeoPoint(47.5, 8.5, 490.0)
    # ArduPilot SITL puts degE7 into the float fields (seen on ArduCopter 4.7-dev)
    scaled = old | {"lat": -353632608.0, "lon": 1491652300.0}
    position = ground_truth_from("SIM_STATE", scaled, 0.0).position
    assert (position.lat_deg, position.lon_deg) == pytest.approx((-35.3632608, 149.16523))


@pytest.mark.parametrize("name, fields", [
    ("HIL_STATE_QUATERNION", _hil_fields(lat=0, lon=0)),      # no position yet
    ("HIL_STATE_QUATERNION", _hil_fields(attitude_quaternion=[0.0, 0.0, 0.0, 0.0])),
    ("HIL_STATE_QUATERNION", _hil_fields(rollspeed=math.nan)),
    ("ATTITUDE", {}),                                          # not a ground-truth message
])
def test_messages_without_a_usable_truth_give_none(name: str, fields: dict) -> None:
    assert ground_truth_from(name, fields, 0.0) is None


def test_the_pose_is_carried_forward_to_now_but_not_far() -> None:
    truth = GroundTruth(ORIGIN, 0.0, 0.0, 0.0, (2.0, 0.0, -1.0), (0.0, 0.0, 1.0), time_s=10.0)
    pose = truth.pose(ORIGIN, now_s=10.05)
    assert (pose.north_m, pose.down_m, pose.yaw_rad) == pytest.approx((0.1, -0.05, 0.05))
    assert truth.pose(ORIGIN, now_s=12.0).north_m == pytest.approx(0.2)  # 0.1 s at most
    assert truth.pose(ORIGIN, now_s=9.0).north_m == pytest.approx(0.0)   # never backwards


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_built_in_vehicle_sends_its_true_pose_on_request(make_pair, autopilot: str,
                                                             backend: str) -> None:
    fc, vehicle = make_pair(autopilot, backend=backend)
    fc.connect(timeout_s=10)
    fly_for(fc, 0.5)
    assert fc.telemetry.ground_truth is None  # off until asked, as on the real SITLs
    world = WorldPose(fc, fc.clock)
    assert world.anchor() == GROUND_TRUTH
    fc.wait_ready(timeout_s=90)
    fc.arm()
    fc.takeoff(3.0)
    fly_for(fc, 3.0)  # hovering: a sample's age (MAVSDK's callbacks lag under load) moves nothing
    pose, truth = world.pose(), vehicle.pose
    assert (pose.north_m, pose.east_m, pose.down_m) == pytest.approx(
        (truth.north_m, truth.east_m, truth.down_m), abs=0.05)
    assert pose.yaw_rad == pytest.approx(truth.yaw_rad, abs=0.01)


def test_without_ground_truth_the_world_follows_the_estimate(scripted) -> None:
    fc, peer = scripted()  # a flight controller that acknowledges the request, sends nothing
    peer.mav.local_position_ned_send(0, 1.5, -2.0, -0.1, 0, 0, 0)
    peer.mav.attitude_send(0, 0.0, 0.0, 0.3, 0, 0, 0)
    world = WorldPose(fc, fc.clock)
    assert world.anchor() == ESTIMATE
    requests = [m for _, m in peer.messages("COMMAND_LONG")
                if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL]
    assert [int(m.param1) for m in requests] == [mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION]
    peer.mav.local_position_ned_send(0, 2.5, -2.0, -3.0, 0, 0, 0)
    fly_for(fc, 0.1)
    assert world.pose().north_m == pytest.approx(2.5)       # the local frame, as reported
    assert world.estimate().north_m == pytest.approx(1.0)   # from where it stood at the anchor
