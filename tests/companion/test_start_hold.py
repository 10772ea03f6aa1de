"""The steer onto a trial's true start (companion/start_hold.py)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion import start_hold
from companion.campaign.starts import StartPose
from sitl.pose import Pose

START = StartPose(2.0, -1.0, 6.0, 90.0)


def _truth(north: float, east: float, altitude: float, yaw_deg: float) -> Pose:
    return Pose.from_cli(north, east, altitude, yaw_deg)


def test_on_the_start_it_is_there_and_asks_for_nothing() -> None:
    setpoint, there = start_hold.toward_start(START, _truth(2.0, -1.0, 6.0, 90.0))
    assert there
    assert setpoint == pytest.approx((0.0, 0.0, 0.0, 0.0), abs=1e-9)


def test_a_start_north_of_a_vehicle_facing_east_is_to_its_left() -> None:
    setpoint, there = start_hold.toward_start(START, _truth(1.8, -1.0, 6.0, 90.0))
    forward, right, down, yaw_rate = setpoint
    assert there  # 0.2 m off: within the tolerance, still steered
    assert forward == pytest.approx(0.0, abs=1e-9)
    assert right == pytest.approx(-0.2 * start_hold.GAIN_PER_S)
    assert down == 0.0 and yaw_rate == 0.0


def test_too_low_climbs_and_too_far_is_not_there() -> None:
    setpoint, there = start_hold.toward_start(START, _truth(2.0, -1.0, 5.0, 90.0))
    assert not there
    assert setpoint[2] == -start_hold.MAX_DOWN_M_S  # up, at most this fast


def test_a_heading_off_by_more_than_the_tolerance_turns_toward_it() -> None:
    setpoint, there = start_hold.toward_start(START, _truth(2.0, -1.0, 6.0, 80.0))
    assert not there
    assert setpoint[3] > 0  # clockwise, toward 90 degrees


@given(north=st.floats(-30, 30), east=st.floats(-30, 30), altitude=st.floats(1, 40),
       yaw=st.floats(0, 360))
def test_the_setpoint_is_bounded_and_points_at_the_start(north, east, altitude, yaw) -> None:
    truth = _truth(north, east, altitude, yaw)
    (forward, right, down, yaw_rate), _ = start_hold.toward_start(START, truth)
    assert math.hypot(forward, right) <= start_hold.MAX_XY_M_S + 1e-9
    assert abs(down) <= start_hold.MAX_DOWN_M_S and abs(yaw_rate) <= start_hold.MAX_YAW_RATE_RAD_S
    # the body-frame velocity, turned to the world, points at the start
    c, s = math.cos(truth.yaw_rad), math.sin(truth.yaw_rad)
    north_v, east_v = c * forward - s * right, s * forward + c * right
    to_start = (START.north_m - north, START.east_m - east)
    assert north_v * to_start[0] + east_v * to_start[1] >= -1e-9
