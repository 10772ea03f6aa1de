"""The camera: intrinsics, closed-form ground truth, and rendered frames agreeing with it."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sitl.camera import Camera, CameraParams, CameraPose, PadInImage, project_points
from sitl.marker import MarkerParams
from sitl.pose import Pose
from sitl.world import INK_BGR, SHEET_BGR, World, WorldParams

INK = float(np.mean(INK_BGR))
SHEET = float(np.mean(SHEET_BGR))


@pytest.fixture(scope="module")
def clean_camera() -> Camera:
    return Camera(CameraParams(), World(WorldParams.clean(), seed=3))


def test_default_intrinsics_match_the_reference_camera() -> None:
    params = CameraParams()
    assert params.focal_px == pytest.approx(640.0)
    assert params.center_px == (639.5, 359.5)
    assert CameraParams(hfov_deg=60).focal_px == pytest.approx(640 / math.tan(math.radians(30)))
    with pytest.raises(ValueError):
        CameraParams(hfov_deg=180)
    with pytest.raises(ValueError):
        CameraParams(width_px=0)


@pytest.mark.parametrize("alt", [2.0, 5.0, 11.0])
def test_hover_over_the_pad_sees_it_below_the_centre(clean_camera: Camera, alt: float) -> None:
    # The camera is 0.5 m ahead and 0.1 m below the centre of mass.
    truth = clean_camera.ground_truth(Pose.from_cli(0, 0, alt, 0))
    assert truth is not None
    assert truth.x_px == pytest.approx(0.0, abs=1e-9)
    assert truth.y_px == pytest.approx(640 * 0.5 / (alt - 0.1))
    assert truth.theta_rad == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("yaw_deg, theta", [(90, -math.pi / 2), (-90, math.pi / 2),
                                            (180, math.pi), (30, -math.pi / 6)])
def test_heading_reads_clockwise_from_image_up(clean_camera: Camera, yaw_deg: float,
                                               theta: float) -> None:
    truth = clean_camera.ground_truth(Pose.from_cli(0, 0, 6, yaw_deg))
    assert truth is not None
    assert truth.theta_rad == pytest.approx(theta)
    assert -math.pi < truth.theta_rad <= math.pi


@pytest.mark.parametrize("roll_deg, pitch_deg", [(0, 15), (-12, 0), (20, -20), (7, 18)])
def test_tilt_moves_the_nadir_point_as_a_pinhole_does(roll_deg: float, pitch_deg: float) -> None:
    # With the camera at the body's centre the pad under the vehicle sits where the nadir ray
    # meets the image: the body-frame nadir is (-sin p, cos p sin r, cos p cos r) for ZYX angles.
    params = CameraParams(mount_forward_m=0.0, mount_down_m=0.0)
    camera = Camera(params, World(WorldParams.clean(), seed=0))
    truth = camera.ground_truth(Pose.from_cli(0, 0, 7, 0, roll_deg, pitch_deg))
    r, p = math.radians(roll_deg), math.radians(pitch_deg)
    assert truth is not None
    assert truth.x_px == pytest.approx(640 * math.tan(r))
    assert truth.y_px == pytest.approx(640 * math.tan(p) / math.cos(r))


def test_non_finite_pose_is_a_clear_error(clean_camera: Camera) -> None:
    with pytest.raises(ValueError, match="finite pose"):
        clean_camera.render(Pose.from_cli(math.nan, 0, 5, 0))
    with pytest.raises(ValueError, match="finite pose"):
        clean_camera.ground_truth(Pose.from_cli(0, 0, math.inf, 0))


def test_out_of_view_and_behind_give_none(clean_camera: Camera) -> None:
    assert clean_camera.ground_truth(Pose.from_cli(40, 0, 5, 0)) is None
    assert clean_camera.ground_truth(Pose.from_cli(0, 0, 5, 0, roll_deg=180)) is None
    edge = clean_camera.ground_truth(Pose.from_cli(0, 1.5, 2, 0))
    assert edge is not None and not edge.fully_in_view
    assert edge.to_measurement().x_px == edge.x_px


def _part_outline_world(world: World, part: str) -> np.ndarray:
    m = world.params.marker
    if part == "square":
        cx, hx, hy = m.part_offset_m, m.square_side_m / 2, m.square_side_m / 2
    else:
        cx, hx, hy = -m.part_offset_m, m.rect_width_m / 2, m.rect_length_m / 2
    n, e = world.pad_to_world(np.array([cx + hx, cx + hx, cx - hx, cx - hx]),
                              np.array([-hy, hy, hy, -hy]))
    return np.column_stack([n, e, np.zeros(4)])


def _rendered_centroid(gray: np.ndarray, inside_px: np.ndarray) -> np.ndarray:
    """Darkness-weighted centroid of the dark blob containing ``inside_px`` (col, row)."""
    _, labels = cv2.connectedComponents((gray < (INK + SHEET) / 2).astype(np.uint8))
    label = labels[int(round(inside_px[1])), int(round(inside_px[0]))]
    assert label != 0, "no dark blob where the part should be"
    # Dilate to take in the anti-aliased rim the threshold cut off.
    mask = cv2.dilate((labels == label).astype(np.uint8), np.ones((5, 5), np.uint8))
    rows, cols = np.nonzero(mask)
    weight = np.clip((SHEET - gray[rows, cols]) / (SHEET - INK), 0.0, 1.0)
    return np.array([np.sum(cols * weight), np.sum(rows * weight)]) / np.sum(weight)


def _projected_outline(camera: Camera, pose: Pose, part: str) -> np.ndarray | None:
    uv, depth = project_points(camera.params, CameraPose.of(camera.params, pose),
                               _part_outline_world(camera.world, part))
    w, h = camera.params.width_px, camera.params.height_px
    if np.any(depth <= 0) or uv.min() < 3 or uv[:, 0].max() > w - 4 or uv[:, 1].max() > h - 4:
        return None
    return uv


def _poses_with_parts_in_view(seed: int, altitudes: tuple[float, ...], per_altitude: int,
                              max_tilt_deg: float) -> list[Pose]:
    """Random poses (offsets across the view, any yaw, tilt up to ``max_tilt_deg``), kept when
    both parts are wholly in the frame; ground truth needs no rendering, so this is cheap."""
    rng = np.random.default_rng(seed)
    probe = Camera(CameraParams(), World(WorldParams.clean(), seed=3))
    poses: list[Pose] = []
    for alt in altitudes:
        kept = 0
        while kept < per_altitude:
            pose = Pose.from_cli(rng.uniform(-alt / 3, alt / 3), rng.uniform(-alt / 2, alt / 2),
                                 alt, rng.uniform(0, 360), rng.uniform(-1, 1) * max_tilt_deg,
                                 rng.uniform(-1, 1) * max_tilt_deg)
            if all(_projected_outline(probe, pose, part) is not None
                   for part in ("square", "rectangle")):
                poses.append(pose)
                kept += 1
    return poses


LEVEL_POSES = _poses_with_parts_in_view(11, (2.0, 3.5, 6.0, 9.0, 12.0), 4, 0.0)
TILTED_POSES = _poses_with_parts_in_view(5, (2.0, 2.5, 4.0, 7.0, 10.0, 12.0), 3, 20.0)


@pytest.mark.parametrize("pose", LEVEL_POSES, ids=lambda p: f"alt{p.altitude_m:.1f}")
def test_level_view_pad_centroid_matches_ground_truth(clean_camera: Camera, pose: Pose) -> None:
    # Level camera: the ground maps to the image by a similarity, so the midpoint of the parts'
    # pixel centroids is the projected pad centre and their direction is the heading.
    truth = clean_camera.ground_truth(pose)
    assert truth is not None
    outlines = {part: _projected_outline(clean_camera, pose, part)
                for part in ("square", "rectangle")}
    gray = clean_camera.render_gray(pose)
    centroids = {part: _rendered_centroid(gray, outline.mean(axis=0))  # type: ignore[union-attr]
                 for part, outline in outlines.items()}
    centre = (centroids["square"] + centroids["rectangle"]) / 2 - clean_camera.params.center_px
    assert np.hypot(centre[0] - truth.x_px, centre[1] - truth.y_px) < 1.0
    dx, dy = centroids["square"] - centroids["rectangle"]
    assert abs(math.remainder(math.atan2(dx, -dy) - truth.theta_rad, 2 * math.pi)) < 0.01


@pytest.mark.parametrize("pose", TILTED_POSES, ids=lambda p: f"alt{p.altitude_m:.1f}")
def test_tilted_view_parts_render_where_they_project(clean_camera: Camera, pose: Pose) -> None:
    # Under tilt each part's pixel centroid is the centroid of its projected outline (a
    # quadrilateral); the pad centre is not the midpoint of those any more (perspective), so
    # the renderer is checked part by part against the projection the ground truth uses.
    gray = clean_camera.render_gray(pose)
    for part in ("square", "rectangle"):
        outline = _projected_outline(clean_camera, pose, part)
        assert outline is not None
        moments = cv2.moments(outline.astype(np.float32))
        expected = np.array([moments["m10"], moments["m01"]]) / moments["m00"]
        assert np.linalg.norm(_rendered_centroid(gray, expected) - expected) < 1.0


def test_ground_truth_is_the_projection_of_the_pad_centre(clean_camera: Camera) -> None:
    # Cross-check against OpenCV's own projection for a tilted, yawed, offset pose.
    pose = Pose.from_cli(0.4, -0.3, 6.0, 123.0, 11.0, -7.0)
    cam = CameraPose.of(clean_camera.params, pose)
    rvec, _ = cv2.Rodrigues(cam.rotation_cam_from_world)
    tvec = -cam.rotation_cam_from_world @ cam.position_world_m
    pad = clean_camera.world.pad_points_world_m()
    uv, _ = cv2.projectPoints(pad["centre"][None, :], rvec, tvec,
                              clean_camera.params.intrinsics(), None)
    truth = clean_camera.ground_truth(pose)
    assert truth is not None
    assert truth.x_px == pytest.approx(uv[0, 0, 0] - 639.5, abs=1e-6)
    assert truth.y_px == pytest.approx(uv[0, 0, 1] - 359.5, abs=1e-6)


def test_pad_pose_in_the_world_moves_the_ground_truth() -> None:
    world = World(WorldParams.clean().with_pad(2.0, -1.0, math.radians(45)), seed=0)
    camera = Camera(CameraParams(), world)
    truth = camera.ground_truth(Pose.from_cli(2.0 - 0.5, -1.0, 8, 0))
    assert truth == PadInImage(pytest.approx(0.0, abs=1e-9), pytest.approx(0.0, abs=1e-9),
                               pytest.approx(math.pi / 4), True)


def test_render_shapes_and_sky_above_the_horizon(clean_camera: Camera) -> None:
    level = Pose.from_cli(0, 0, 5, 0)
    bgr = clean_camera.render(level)
    gray = clean_camera.render_gray(level)
    assert bgr.shape == (720, 1280, 3) and bgr.dtype == np.uint8
    assert gray.shape == (720, 1280) and gray.dtype == np.uint8
    # BGR and grey views agree on luminance.
    assert np.abs(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(int) - gray).mean() < 2.0
    # Nose 75 degrees up: the top of the image looks above the horizon, the bottom at ground.
    steep = clean_camera.render(Pose.from_cli(0, 0, 5, 0, pitch_deg=75))
    sky = np.array([236, 214, 196])
    assert np.all(steep[:20].reshape(-1, 3) == sky)
    assert not np.all(steep[-20:].reshape(-1, 3) == sky)


def test_larger_marker_params_render_a_larger_pad() -> None:
    small = MarkerParams().scaled(0.5)
    world = World(WorldParams.clean(marker=small), seed=0)
    camera = Camera(CameraParams(), world)
    pose = Pose.from_cli(-0.5, 0, 4, 0)
    gray = camera.render_gray(pose)
    # The scaled ring's outer radius, 0.428 m at 3.9 m from the lens: ~70 px to the ring's
    # outer edge from the centre: 62 px out is ink, 74 px out is the white sheet.
    cy, cx = 359.5, 639.5
    assert gray[int(cy), int(cx + 62)] < 80
    assert gray[int(cy), int(cx + 74)] > 150
