"""The camera's ground velocity (companion/ground_flow.py), on rendered frames of the real world
model: the centre of mass's velocity, whatever the body's lean and turn."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.ground_flow import INTERVAL_S, STRIDE_S, GroundFlow
from sitl.camera import Camera, CameraParams
from sitl.pose import Pose
from sitl.world import World, WorldParams

PARAMS = CameraParams()
CAMERA = Camera(PARAMS, World(WorldParams(), seed=np.random.default_rng(0)))
FRAME_S = 0.04  # 25 frames a second


def measured(velocity_ne: tuple[float, float], camera_height_m: float, roll_rate: float,
             pitch_rate: float, yaw_rate: float, seconds: float = 1.2,
             descent_m_s: float = 0.0, misread: dict[int, float] | None = None) -> list:
    """Fly a straight line at ``velocity_ne`` (and down at ``descent_m_s``) while leaning and
    turning at the given rates (rad/s), one frame every FRAME_S; what the flow measured.
    ``misread``: frame number -> the height the rangefinder gave instead."""
    flow, out = GroundFlow(PARAMS), []
    for i in range(round(seconds / FRAME_S)):
        t = i * FRAME_S
        height_m = camera_height_m - descent_m_s * t
        pose = Pose(0.3 + velocity_ne[0] * t, -0.2 + velocity_ne[1] * t,
                    -(height_m + PARAMS.mount_down_m), 0.08 + roll_rate * t,
                    -0.05 + pitch_rate * t, 0.7 + yaw_rate * t)
        answer = flow.update(t, CAMERA.render_gray(pose), pose.roll_rad, pose.pitch_rad,
                             pose.yaw_rad, (misread or {}).get(i, height_m))
        if answer is not None:
            out.append(answer)
    return out


@pytest.mark.parametrize("height_m", [1.0, 3.0])
@pytest.mark.parametrize("rates", [(0.0, 0.0, 0.0), (0.05, -0.05, 0.4)])
def test_the_centre_of_mass_s_velocity_whatever_the_lean_and_turn(height_m, rates):
    answers = measured((0.2, -0.1), height_m, *rates)
    assert len(answers) >= 4
    for answer in answers:
        assert INTERVAL_S - 1e-9 <= answer.to_s - answer.from_s <= INTERVAL_S + STRIDE_S
        assert answer.north_m_s == pytest.approx(0.2, abs=0.02)
        assert answer.east_m_s == pytest.approx(-0.1, abs=0.02)


def test_a_fast_descent_s_zoom_is_not_read_as_motion():
    # 1.5 m/s down from 4 m: the view grows 8 % between the frames compared
    answers = measured((0.2, -0.1), 4.0, 0.0, 0.0, 0.0, descent_m_s=1.5)
    assert len(answers) >= 4
    for answer in answers:
        assert (answer.north_m_s, answer.east_m_s) == pytest.approx((0.2, -0.1), abs=0.03)


def test_a_rangefinder_outlier_is_not_read_as_motion():
    # 2.4 m read once at 1 m (seen in a campaign: the zoom taken out of that pair was wrong)
    answers = measured((-0.3, 0.2), 1.0, 0.0, 0.0, 0.0, seconds=2.0, misread={27: 2.4})
    assert len(answers) >= 6
    for answer in answers:
        assert (answer.north_m_s, answer.east_m_s) == pytest.approx((-0.3, 0.2), abs=0.03)


def test_turning_on_the_spot_is_no_motion_though_the_camera_swings():
    # 0.4 rad/s about the centre of mass swings the camera, 0.5 m ahead, at 0.2 m/s
    for answer in measured((0.0, 0.0), 1.0, 0.0, 0.0, 0.4):
        assert math.hypot(answer.north_m_s, answer.east_m_s) < 0.02


def test_too_low_or_too_high_measures_nothing():
    assert measured((0.2, 0.0), 0.2, 0.0, 0.0, 0.0) == []
    assert measured((0.2, 0.0), 12.0, 0.0, 0.0, 0.0, seconds=0.5) == []


def test_a_measurement_every_stride_each_over_at_least_the_interval():
    answers = measured((0.2, -0.1), 1.0, 0.0, 0.0, 0.0)
    assert len(answers) >= (1.2 - INTERVAL_S - STRIDE_S) / STRIDE_S
    assert np.diff([answer.to_s for answer in answers]) == pytest.approx(STRIDE_S)
    for answer in answers:  # the newest kept frame old enough: at most a stride older
        assert INTERVAL_S - 1e-9 <= answer.to_s - answer.from_s <= INTERVAL_S + STRIDE_S
