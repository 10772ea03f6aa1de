"""The detector on frames rendered by ``sitl``: accuracy, no guesses, fast == reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.camera import Camera, CameraParams, CameraPose, project_points
from sitl.marker import expected_sizes_px
from sitl.pose import Pose
from sitl.world import World, WorldParams
from zynq.measurement import PadDetector
from zynq.pl import FastPipeline, ReferencePipeline
from zynq.ps import MarkerDetector
from zynq.ps.detector import MAX_REJECTED_FRAMES, SETTLED_FRAMES


def heading_error_deg(a: float, b: float) -> float:
    return abs(math.degrees(math.remainder(a - b, 2 * math.pi)))


def random_pose(rng: np.random.Generator, altitude_m: float, away_m: float = 0.0) -> Pose:
    """Offsets across the view (the experiment protocol's start box), any yaw, and a tilt of
    up to 15 degrees in a random direction."""
    tilt, direction = math.radians(rng.uniform(0, 15)), rng.uniform(0, 2 * math.pi)
    return Pose(rng.uniform(-altitude_m / 3, altitude_m / 3) + away_m,
                rng.uniform(-altitude_m / 2, altitude_m / 2), -altitude_m,
                tilt * math.cos(direction), tilt * math.sin(direction), rng.uniform(0, 2 * math.pi))


def ring_margin_px(camera: Camera, pose: Pose) -> float:
    """How far the pad's outer ring stays from the frame's edges (negative: cut)."""
    uv, _ = project_points(camera.params, CameraPose.of(camera.params, pose),
                           camera.world.pad_points_world_m()["ring"])
    w, h = camera.params.width_px, camera.params.height_px
    return float(min(uv[:, 0].min() + 0.5, w - 0.5 - uv[:, 0].max(),
                     uv[:, 1].min() + 0.5, h - 0.5 - uv[:, 1].max()))


@pytest.fixture(scope="module")
def cameras() -> list[Camera]:
    # Default world: texture, shadows, lighting gradient, vignetting, noise and distractors on.
    return [Camera(CameraParams(), World(WorldParams(), seed=seed)) for seed in (11, 12)]


@pytest.fixture(scope="module")
def in_view(cameras):
    rng = np.random.default_rng(2026)
    frames = []
    for i, altitude in enumerate(np.linspace(2.0, 12.0, 36)):
        camera = cameras[i % 2]
        pose = random_pose(rng, float(altitude))
        frames.append((camera.render(pose), camera.ground_truth(pose), float(altitude),
                       ring_margin_px(camera, pose)))
    return frames


def test_marker_detector_is_a_pad_detector() -> None:
    detector: PadDetector = MarkerDetector()
    assert callable(detector.measure)


def test_position_and_heading_match_ground_truth_whenever_the_pad_is_in_view(in_view) -> None:
    detector = MarkerDetector()
    checked = 0
    for frame, truth, altitude, margin in in_view:
        # "In view" with a few pixels to spare: a blurred ring touching the border is cut.
        if truth is None or not truth.fully_in_view or margin < 3.0:
            continue
        detector.reset()  # each pose is a landing of its own: no heading carried over
        found = detector.measure(frame, *expected_sizes_px(altitude))
        assert found is not None, f"pad missed at {altitude:.2f} m"
        assert math.hypot(found.x_px - truth.x_px, found.y_px - truth.y_px) <= 2.0
        assert heading_error_deg(found.theta_rad, truth.theta_rad) <= 1.0
        checked += 1
    assert checked >= 20  # most of the sampled poses show the whole pad


def test_no_detection_on_frames_without_the_pad(cameras) -> None:
    rng = np.random.default_rng(7)
    detector = MarkerDetector()
    frames = 0
    for i in range(16):
        camera = cameras[i % 2]
        altitude = float(rng.uniform(2.0, 12.0))
        if i % 2:
            pose = random_pose(rng, altitude, away_m=2.5 * altitude + 3.0)
        else:  # look straight at a distractor: dark shapes of the pad's sizes
            d = camera.world.distractors[i % len(camera.world.distractors)]
            pose = Pose(d.north_m - 0.5, d.east_m, -altitude, 0.0, 0.0, rng.uniform(0, 6.28))
        if camera.ground_truth(pose) is not None:
            continue
        frames += 1
        assert detector.measure(camera.render(pose), *expected_sizes_px(altitude)) is None
    assert frames >= 12


@pytest.mark.parametrize("altitude, yaw_deg", [(1.85, 0), (2.0, 90), (2.0, 180), (2.2, 270)])
def test_late_descent_reports_the_pad_from_square_and_rectangle(cameras, altitude,
                                                                yaw_deg) -> None:
    # Centred over the pad: the camera, 0.5 m ahead, sees the ring cut by the image border.
    camera = cameras[0]
    pose = Pose.from_cli(0.0, 0.0, altitude, yaw_deg, 2.0, -2.0)
    truth = camera.ground_truth(pose)
    assert truth is not None and not truth.fully_in_view
    detection = MarkerDetector().detect(camera.render(pose), *expected_sizes_px(altitude))
    assert detection.match is not None and detection.match.ring is None
    found = detection.measurement
    # Without the ring there is no perspective correction: about 1-2 px off at 2 m.
    assert math.hypot(found.x_px - truth.x_px, found.y_px - truth.y_px) <= 3.0
    assert heading_error_deg(found.theta_rad, truth.theta_rad) <= 1.0


def test_wrong_expected_sizes_find_nothing(in_view) -> None:
    frame, truth, altitude, _ = next(f for f in in_view if f[1] is not None and f[1].fully_in_view)
    ring, square = expected_sizes_px(altitude)
    detector = MarkerDetector()
    assert detector.measure(frame, ring * 2, square * 2) is None
    assert detector.measure(frame, ring // 2, square // 2) is None
    with pytest.raises(ValueError, match="positive"):
        detector.measure(frame, 0, square)


def test_fast_and_reference_give_the_same_binary_objects_and_pad(in_view) -> None:
    fast, reference = MarkerDetector(FastPipeline()), MarkerDetector(ReferencePipeline())
    for frame, _, altitude, _ in in_view[::6]:
        sizes = expected_sizes_px(altitude)
        a, b = fast.detect(frame, *sizes), reference.detect(frame, *sizes)
        assert np.array_equal(a.pl.binary, b.pl.binary)
        assert np.array_equal(a.pl.table, b.pl.table)
        assert a.measurement == b.measurement


def test_strong_lighting_gradient_vignetting_and_noise() -> None:
    world = World(WorldParams(lighting_gradient=0.9, vignetting=0.5, noise_std=6.0), seed=21)
    camera, detector = Camera(CameraParams(), world), MarkerDetector()
    rng = np.random.default_rng(3)
    checked = 0
    for altitude in np.linspace(2.5, 12.0, 10):
        pose = random_pose(rng, float(altitude))
        truth = camera.ground_truth(pose)
        if truth is None or not truth.fully_in_view or ring_margin_px(camera, pose) < 3.0:
            continue
        detector.reset()  # unrelated poses: no heading carried over
        found = detector.measure(camera.render(pose), *expected_sizes_px(float(altitude)))
        assert found is not None
        assert math.hypot(found.x_px - truth.x_px, found.y_px - truth.y_px) <= 2.0
        assert heading_error_deg(found.theta_rad, truth.theta_rad) <= 1.0
        checked += 1
    assert checked >= 5


def test_a_heading_jump_is_a_misread_unless_it_persists(cameras) -> None:
    camera, sizes = cameras[0], expected_sizes_px(3.0)
    facing = {yaw: camera.render(Pose.from_cli(0.0, 0.0, 3.0, yaw, 0.0, 0.0)) for yaw in (0, 90)}
    detector = MarkerDetector()
    # a first sighting does not guard yet: the heading must hold for a while
    assert detector.measure(facing[90], *sizes) is not None
    seen = [detector.measure(facing[0], *sizes) for _ in range(SETTLED_FRAMES)]
    first = seen[-1]
    assert first is not None
    # the pad turned 90 degrees in one frame: it did not, the frame was misread
    assert detector.measure(facing[90], *sizes) is None
    assert detector.prior_heading_rad == first.theta_rad
    # ... but a full pad that keeps saying so wins: the prior was the wrong one
    seen = [detector.measure(facing[90], *sizes) for _ in range(MAX_REJECTED_FRAMES)]
    assert seen[-1] is not None
    assert heading_error_deg(seen[-1].theta_rad, first.theta_rad) == pytest.approx(90.0, abs=1.0)
    assert heading_error_deg(detector.prior_heading_rad, seen[-1].theta_rad) < 0.01
