"""SET_POSITION_TARGET_LOCAL_NED frames and type masks, resolved into world targets."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sitl.vehicle.setpoints import (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_LOCAL_NED,
                                    FRAME_LOCAL_OFFSET_NED, resolve_target)

POSITION_ONLY = 0b0000_1101_1111_1000
VELOCITY_ONLY = 0b0000_1101_1100_0111
VELOCITY_YAW_RATE = 0b0000_0101_1100_0111
HERE = [10.0, -4.0, -6.0]


def resolve(frame, mask, pos=(0, 0, 0), vel=(0, 0, 0), yaw=0.0, yaw_rate=0.0, heading=0.0):
    return resolve_target(frame, mask, pos, vel, yaw, yaw_rate, HERE, heading, 1.5)


def test_local_ned_position_is_absolute_and_velocity_world_aligned():
    t = resolve(FRAME_LOCAL_NED, POSITION_ONLY, pos=(1.0, 2.0, -3.0), heading=1.0)
    assert t.pos == (1.0, 2.0, -3.0) and t.vel == (None, None, None)
    assert t.yaw is None and t.yaw_rate is None and t.received_s == 1.5
    t = resolve(FRAME_LOCAL_NED, VELOCITY_ONLY, vel=(1.0, 0.0, 0.5), heading=1.0)
    assert t.vel == (1.0, 0.0, 0.5) and t.velocity_only


@settings(deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(-5, 5), st.floats(-5, 5), st.floats(-2, 2))
def test_body_velocity_is_rotated_by_yaw_only(heading, fwd, right, down):
    for frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
        t = resolve(frame, VELOCITY_YAW_RATE, vel=(fwd, right, down), yaw_rate=0.2,
                    heading=heading)
        vn, ve, vd = t.vel
        assert math.isclose(vn, fwd * math.cos(heading) - right * math.sin(heading), abs_tol=1e-9)
        assert math.isclose(ve, fwd * math.sin(heading) + right * math.cos(heading), abs_tol=1e-9)
        assert vd == down and t.yaw_rate == 0.2 and t.yaw is None


def test_offset_frames_are_relative_to_the_vehicle():
    t = resolve(FRAME_LOCAL_OFFSET_NED, POSITION_ONLY, pos=(1.0, 1.0, -1.0), heading=2.0)
    assert t.pos == (11.0, -3.0, -7.0)
    t = resolve(FRAME_BODY_OFFSET_NED, POSITION_ONLY, pos=(2.0, 0.0, 1.0),
                heading=math.pi / 2)
    assert t.pos[0] == pytest.approx(10.0) and t.pos[1] == pytest.approx(-2.0)
    assert t.pos[2] == -5.0


def test_nan_fields_are_unset_and_useless_messages_are_rejected():
    t = resolve(FRAME_LOCAL_NED, 0, pos=(float("nan"), 1.0, -2.0), vel=(0.5, float("nan"), 0.0),
                yaw=float("nan"), yaw_rate=float("nan"))
    assert t.pos == (None, 1.0, -2.0) and t.vel == (0.5, None, 0.0)
    assert t.yaw is None and t.yaw_rate is None
    assert resolve(FRAME_LOCAL_NED, 0b0000_1101_1111_1111) is None  # everything ignored
    assert resolve(3, VELOCITY_ONLY) is None  # MAV_FRAME_GLOBAL_RELATIVE_ALT: not here
