"""The last metre's hold: what it sums of the vehicle's motion, and the way back it asks for."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from companion.blind_hold import LIMIT_M_S, MAX_STEP_S, BlindHold


def test_it_sums_the_velocity_into_how_far_the_vehicle_has_gone():
    hold = BlindHold()
    for i in range(51):                       # 1 s at 0.1 m/s north, then 0.2 m/s east
        hold.track(0.02 * i, (0.1, 0.0))
    for i in range(51, 101):
        hold.track(0.02 * i, (0.0, 0.2))
    # the step between the two (0.02 s) is a trapezoid: half of each
    assert hold.north_m == pytest.approx(0.1 * 1.0 + 0.02 * 0.1 / 2, abs=1e-9)
    assert hold.east_m == pytest.approx(0.2 * 0.98 + 0.02 * 0.2 / 2, abs=1e-9)


def test_no_motion_before_two_velocities_nor_across_a_gap_or_a_missing_one():
    hold = BlindHold(damping=0.0)
    hold.track(0.0, (1.0, 1.0))
    assert (hold.north_m, hold.east_m) == (0.0, 0.0)
    hold.track(0.02, None)                    # no telemetry yet: nothing is summed
    hold.track(0.02 + MAX_STEP_S + 0.1, (1.0, 1.0))  # a gap longer than MAX_STEP_S
    assert (hold.north_m, hold.east_m) == (0.0, 0.0)
    assert hold.velocity_body(0.0) == (0.0, 0.0)


@given(st.floats(-math.pi, math.pi), st.floats(0.001, 0.1), st.floats(-math.pi, math.pi))
def test_the_way_back_points_back_in_the_body_frame_and_is_bounded(bearing, speed, yaw):
    hold = BlindHold(damping=0.0)
    velocity = (speed * math.cos(bearing), speed * math.sin(bearing))
    hold.track(0.0, velocity)
    hold.track(0.1, velocity)                 # gone 0.1 * speed along the bearing
    forward, right = hold.velocity_body(yaw)
    back_north = forward * math.cos(yaw) - right * math.sin(yaw)
    back_east = forward * math.sin(yaw) + right * math.cos(yaw)
    asked = math.hypot(back_north, back_east)
    assert asked == pytest.approx(min(2.5 * 0.1 * speed, LIMIT_M_S), rel=1e-6)
    # opposite to where it went
    assert back_north * velocity[0] + back_east * velocity[1] < 0
    assert abs(back_north * velocity[1] - back_east * velocity[0]) < 1e-9


def test_it_brakes_a_motion_before_any_distance_is_gone():
    """Handed over while still moving 0.15 m/s east (as on real PX4): at once it asks for as
    much against it, facing north (east is to the right); then the way back adds to that."""
    hold = BlindHold()
    hold.track(0.0, (0.0, 0.15))
    assert hold.velocity_body(0.0) == pytest.approx((0.0, -0.15))
    hold.track(0.2, (0.0, 0.15))              # 0.03 m gone
    assert hold.velocity_body(0.0) == pytest.approx((0.0, -0.15 - 2.5 * 0.03))
    assert BlindHold(damping=0.0).velocity_body(0.0) == (0.0, 0.0)


def test_far_off_it_asks_for_no_more_than_the_limit_and_a_zero_gain_for_nothing():
    hold = BlindHold()
    hold.track(0.0, (5.0, 0.0))
    hold.track(0.2, (5.0, 0.0))               # 1 m gone
    assert hold.velocity_body(0.0) == pytest.approx((-LIMIT_M_S, 0.0))
    off = BlindHold(gain_per_s=0.0, damping=0.0)
    off.track(0.0, (5.0, 0.0))
    off.track(0.2, (5.0, 0.0))
    assert off.velocity_body(1.0) == (0.0, 0.0)
    with pytest.raises(ValueError):
        BlindHold(gain_per_s=-1.0)
    with pytest.raises(ValueError):
        BlindHold(damping=-1.0)
