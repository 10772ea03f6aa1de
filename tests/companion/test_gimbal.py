"""The electronic gimbal: a frame from a leaning camera, turned level, shows the pad where a level
camera at the same place sees it; within the dead band the frame is not touched."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.gimbal import ElectronicGimbal
from sitl.camera import Camera, CameraParams
from sitl.marker import expected_sizes_px
from sitl.pose import Pose, rotation_from_euler
from sitl.world import World, WorldParams
from zynq.ps import MarkerDetector

PARAMS = CameraParams()
CAMERA = Camera(PARAMS, World(WorldParams(), seed=np.random.default_rng(0)))
HEIGHT_M = 3.0


def leaning_and_level(roll_deg: float, pitch_deg: float, yaw_deg: float = 25.0
                      ) -> tuple[Pose, Pose]:
    """A leaning pose over the pad, and the level pose whose camera is at the same place."""
    yaw = math.radians(yaw_deg)
    leaning = Pose(0.2, -0.3, -HEIGHT_M, math.radians(roll_deg), math.radians(pitch_deg), yaw)
    camera_at = leaning.position_ned + leaning.rotation_world_from_body() @ PARAMS.mount_body_m
    centre = camera_at - rotation_from_euler(0.0, 0.0, yaw) @ PARAMS.mount_body_m
    return leaning, Pose(*centre, 0.0, 0.0, yaw)


def detected_centre_px(image: np.ndarray, height_m: float) -> tuple[float, float]:
    found = MarkerDetector().detect(image, *expected_sizes_px(height_m)).measurement
    assert found is not None
    return found.x_px, found.y_px


@pytest.mark.parametrize("roll_deg, pitch_deg", [(12.0, 0.0), (0.0, -15.0), (8.0, -10.0)])
def test_a_leaning_frame_turned_level_shows_the_pad_where_a_level_camera_sees_it(
        roll_deg, pitch_deg):
    leaning, level = leaning_and_level(roll_deg, pitch_deg)
    truth = CAMERA.ground_truth(level)
    raw = CAMERA.ground_truth(leaning)
    # the lean moves the pad in the image by tens of pixels ...
    assert math.hypot(raw.x_px - truth.x_px, raw.y_px - truth.y_px) > 80
    turned = ElectronicGimbal(PARAMS, deadband_deg=0.0).level(
        CAMERA.render_gray(leaning), leaning.roll_rad, leaning.pitch_rad)
    camera_height_m = -(level.position_ned + PARAMS.mount_body_m)[2]
    x, y = detected_centre_px(turned, camera_height_m)
    # ... and the gimbal puts it back, to a pixel or two (the detector's own error)
    assert math.hypot(x - truth.x_px, y - truth.y_px) < 3.0


def test_within_the_dead_band_the_frame_goes_through_untouched():
    gimbal = ElectronicGimbal(PARAMS, deadband_deg=2.0)
    image = CAMERA.render_gray(Pose(0.0, 0.0, -HEIGHT_M))
    assert gimbal.level(image, math.radians(1.2), math.radians(-1.5)) is image
    assert gimbal.correction(math.radians(1.2), math.radians(-1.5)) == (0.0, 0.0)


def test_beyond_the_dead_band_only_the_excess_tilt_is_taken_out():
    gimbal = ElectronicGimbal(PARAMS, deadband_deg=2.0)
    roll, pitch = gimbal.correction(math.radians(6.0), math.radians(-8.0))  # a 10 degree lean
    assert math.degrees(math.hypot(roll, pitch)) == pytest.approx(8.0)
    assert roll / pitch == pytest.approx(6.0 / -8.0)  # in the lean's own direction
    with pytest.raises(ValueError, match="deadband_deg"):
        ElectronicGimbal(PARAMS, deadband_deg=-1.0)
