"""The square-only mode on rendered frames: the last metre of the descent, below where the
rectangle leaves the image (about 1.75 m camera height)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.camera import Camera, CameraParams, CameraPose, project_points
from sitl.marker import expected_sizes_px
from sitl.pose import Pose, wrap_angle
from sitl.world import World, WorldParams
from zynq.ps import MarkerDetector
from zynq.ps.square import SquareParams

CAMERA_DOWN_M = 0.1   # the camera (and rangefinder) sits this far below the centre of mass


@pytest.fixture(scope="module")
def camera() -> Camera:
    return Camera(CameraParams(), World(WorldParams(), seed=11))


def truth(camera: Camera, pose: Pose) -> tuple[float, float, float]:
    """The pad's centre (even outside the image) and heading, as the image conventions say."""
    pad = camera.world.pad_points_world_m()
    uv, _ = project_points(camera.params, CameraPose.of(camera.params, pose),
                           np.array([pad["centre"], pad["square"], pad["rectangle"]]))
    dx, dy = uv[1] - uv[2]
    cx, cy = camera.params.center_px
    return float(uv[0, 0] - cx), float(uv[0, 1] - cy), wrap_angle(math.atan2(dx, -dy))


def sizes(pose: Pose) -> tuple[int, int]:
    """What the companion sends: sizes for the rangefinder's (camera's) height."""
    return expected_sizes_px(-pose.down_m - CAMERA_DOWN_M)


def primed(camera: Camera, prior_rad: float) -> MarkerDetector:
    """A detector that has just seen the full pad with heading ``prior_rad`` (from 2.5 m)."""
    detector = MarkerDetector()
    pose = Pose.from_cli(0.0, 0.0, 2.6, math.degrees(-prior_rad))
    assert detector.measure(camera.render(pose), *sizes(pose)) is not None
    assert detector.prior_heading_rad == pytest.approx(prior_rad, abs=0.01)
    return detector


# Centred or nearly over the pad, heading about aligned (as the controller holds it), small tilt.
LOW_POSES = [
    (0.02, -0.03, 1.7, 0.0, 0.0, 0.0),
    (-0.05, 0.04, 1.5, 3.0, 1.0, -1.0),
    (0.03, 0.0, 1.3, -8.0, -2.0, 1.5),
    (0.0, 0.05, 1.1, 20.0, 1.5, 2.0),
    (0.04, -0.02, 0.95, -2.0, 0.5, -0.5),
    (-0.02, 0.02, 0.85, 4.0, -1.0, 1.0),
    (0.01, 0.0, 0.80, 0.0, 0.0, 0.0),      # camera at 0.7 m: the square nearly at the bottom
]


@pytest.mark.parametrize("pose_args", LOW_POSES)
def test_square_only_within_2_px_and_1_degree_below_the_rectangles_cut_off(camera,
                                                                         pose_args) -> None:
    pose = Pose.from_cli(*pose_args)
    x, y, theta = truth(camera, pose)
    detector = primed(camera, theta + 0.2)    # the prior need not be exact
    detection = detector.detect(camera.render(pose), *sizes(pose))
    assert detection.match is None            # the rectangle is cut: no full pad
    assert detection.square_match is not None
    found = detection.measurement
    assert math.hypot(found.x_px - x, found.y_px - y) <= 2.0
    assert abs(math.degrees(wrap_angle(found.theta_rad - theta))) <= 1.0
    # The centre may lie below the image: it is reported all the same.
    assert detector.prior_heading_rad == found.theta_rad


def test_the_prior_picks_which_of_the_four_headings(camera) -> None:
    # Camera at 0.85 m: the rectangle would be cut whichever side of the square it lay on.
    pose = Pose.from_cli(0.0, 0.0, 0.95, 0.0)
    frame, (ring, square) = camera.render(pose), sizes(pose)
    _, _, theta = truth(camera, pose)
    for quarter in (1, 2, 3):
        detector = primed(camera, theta)
        detector._prior_theta = wrap_angle(theta + quarter * math.pi / 2 + 0.1)
        found = detector.measure(frame, ring, square)
        assert found is not None
        assert abs(wrap_angle(found.theta_rad - theta - quarter * math.pi / 2)) < 0.02
    # Half-way between two headings is no prior at all: nothing.
    detector = primed(camera, theta)
    detector._prior_theta = wrap_angle(theta + math.pi / 4)
    assert detector.measure(frame, ring, square) is None


def test_a_prior_that_puts_the_rectangle_in_view_gives_nothing(camera) -> None:
    # Camera at 1.5 m: a heading turned by 90 or 180 degrees puts the rectangle where the image
    # shows none, so the square is not the pad that prior describes.
    pose = Pose.from_cli(0.0, 0.0, 1.6, 0.0)
    frame, (ring, square) = camera.render(pose), sizes(pose)
    _, _, theta = truth(camera, pose)
    assert primed(camera, theta).measure(frame, ring, square) is not None
    for quarter in (1, 2, 3):
        detector = primed(camera, theta)
        detector._prior_theta = wrap_angle(theta + quarter * math.pi / 2)
        assert detector.measure(frame, ring, square) is None


def test_no_square_only_without_a_full_pad_heading_first(camera) -> None:
    pose = Pose.from_cli(0.0, 0.0, 1.2, 10.0)
    detector = MarkerDetector()
    assert detector.prior_heading_rad is None
    assert detector.measure(camera.render(pose), *sizes(pose)) is None


def test_reset_and_a_long_gap_forget_the_heading(camera) -> None:
    low = Pose.from_cli(0.0, 0.0, 1.2, 0.0)
    frame, (ring, square) = camera.render(low), sizes(low)
    detector = primed(camera, 0.0)
    detector.reset()
    assert detector.measure(frame, ring, square) is None
    detector = primed(camera, 0.0)
    away = Pose.from_cli(30.0, 30.0, 1.2, 0.0)
    blank = camera.render(away)
    for _ in range(detector.max_gap_frames):
        assert detector.measure(blank, ring, square) is None
    assert detector.prior_heading_rad is not None        # a short gap is bridged ...
    assert detector.measure(blank, ring, square) is None
    assert detector.prior_heading_rad is None             # ... a longer one is not
    assert detector.measure(frame, ring, square) is None


def test_no_detection_on_frames_without_the_pad_even_with_a_prior(camera) -> None:
    rng = np.random.default_rng(5)
    frames = 0
    for i in range(12):
        altitude = float(rng.uniform(0.8, 1.8))
        if i % 2:       # plain ground
            pose = Pose.from_cli(float(rng.uniform(4, 20)), float(rng.uniform(4, 20)), altitude,
                                 float(rng.uniform(0, 360)))
        else:           # close-ups of the distractors: dark shapes of the pad's sizes
            d = camera.world.distractors[i % len(camera.world.distractors)]
            pose = Pose(d.north_m - 0.5, d.east_m, -altitude, 0.0, 0.0, float(rng.uniform(0, 6)))
        if camera.ground_truth(pose) is not None or math.hypot(pose.north_m, pose.east_m) < 2.5:
            continue
        detector = primed(camera, float(rng.uniform(-math.pi, math.pi)))
        for prior in np.linspace(-math.pi, math.pi, 8, endpoint=False):
            detector._prior_theta = float(prior)   # whatever the prior, nothing is guessed
            assert detector.measure(camera.render(pose), *sizes(pose)) is None, (i, pose)
        frames += 1
    assert frames >= 8


def test_a_square_without_the_white_sheet_is_not_the_pad(camera) -> None:
    """The band check: the same frame passes with the default band and fails when the band is
    pushed onto the rectangle and the ring (not white)."""
    pose = Pose.from_cli(0.0, 0.0, 1.2, 0.0)
    frame, (ring, square) = camera.render(pose), sizes(pose)
    detector = primed(camera, 0.0)
    assert detector.measure(frame, ring, square) is not None
    strict = MarkerDetector(square_params=SquareParams(band_inner=1.2, band_outer=1.9))
    strict._prior_theta = 0.0
    assert strict.measure(frame, ring, square) is None


def test_a_grey_frame_gives_the_same_measurement(camera) -> None:
    pose = Pose.from_cli(0.03, -0.02, 1.0, 5.0)
    _, _, theta = truth(camera, pose)
    bgr, grey = primed(camera, theta), primed(camera, theta)
    a = bgr.measure(camera.render(pose), *sizes(pose))
    b = grey.measure(camera.render_gray(pose), *sizes(pose))
    assert a is not None and b is not None
    assert math.hypot(a.x_px - b.x_px, a.y_px - b.y_px) < 0.5


def test_bad_square_parameters_are_rejected() -> None:
    with pytest.raises(ValueError, match="max_heading_jump_rad"):
        SquareParams(max_heading_jump_rad=1.0)
    with pytest.raises(ValueError, match="band"):
        SquareParams(band_inner=0.9, band_outer=0.8)
    with pytest.raises(ValueError, match="max_gap_frames"):
        MarkerDetector(max_gap_frames=-1)


def test_square_only_also_covers_the_pad_at_the_image_edge_higher_up(camera) -> None:
    """At 3-9 m with the pad near the edge, the rectangle is often cut while the square is in
    view: with a heading prior (the full pad a few frames earlier) square-only fills those
    frames, within 2 px and 1 degree."""
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(150):
        altitude = float(rng.uniform(3, 9))
        pose = Pose(rng.uniform(-altitude / 2, altitude / 2),
                    rng.uniform(-altitude / 1.1, altitude / 1.1), -altitude,
                    rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08), rng.uniform(0, 2 * math.pi))
        x, y, theta = truth(camera, pose)
        if not (-700 < x < 700 and -420 < y < 420):
            continue
        detector = MarkerDetector()
        detector._prior_theta = wrap_angle(theta + rng.uniform(-0.3, 0.3))
        detection = detector.detect(camera.render(pose), *sizes(pose))
        if detection.match is not None or detection.square_match is None:
            continue
        found = detection.measurement
        assert math.hypot(found.x_px - x, found.y_px - y) <= 2.0, pose
        assert abs(math.degrees(wrap_angle(found.theta_rad - theta))) <= 1.0, pose
        checked += 1
    assert checked >= 5
