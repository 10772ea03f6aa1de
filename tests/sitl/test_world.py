"""The world: seeded and reproducible, textured, cluttered on request, degraded like a sensor."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.cli import main
from sitl.camera import Camera, CameraParams, CameraPose, project_points
from sitl.pose import Pose
from sitl.world import Distractor, World, WorldParams

POSE = Pose.from_cli(0.3, -0.4, 6.0, 35.0, 4.0, -3.0)


def frames(params: WorldParams, seed: int, poses: list[Pose], gray: bool = True) -> list:
    camera = Camera(CameraParams(), World(params, seed=seed))
    return [(camera.render_gray if gray else camera.render)(p) for p in poses]


def test_same_seed_replays_frame_for_frame_and_another_seed_differs() -> None:
    poses = [POSE, Pose.from_cli(0, 0, 9, 200), POSE]
    first = frames(WorldParams(), 4, poses, gray=False)
    again = frames(WorldParams(), 4, poses, gray=False)
    assert all(np.array_equal(a, b) for a, b in zip(first, again))
    # Sensor noise is fresh per frame: the same pose twice is not the same image.
    assert not np.array_equal(first[0], first[2])
    other = frames(WorldParams(), 5, poses[:1], gray=False)
    assert not np.array_equal(first[0], other[0])
    generator = frames(WorldParams(), 4, poses, gray=False)
    assert np.array_equal(generator[1], first[1])


def test_a_frame_does_not_depend_on_which_maps_were_baked_before() -> None:
    # Maps are drawn from world-anchored functions, so a pose rendered from another cached map
    # of the same level differs only by the warp's sub-pixel rounding (1 grey level, rarely).
    params = WorldParams.clean()
    poses = [Pose.from_cli(3 - 0.4 * i, 0.3 * i, 9 - 0.6 * i, 10 * i, 5.0, -4.0)
             for i in range(8)]
    forward = frames(params, 1, poses)
    backward = frames(params, 1, poses[::-1])[::-1]
    for a, b in zip(forward, backward):
        diff = np.abs(a.astype(int) - b)
        assert diff.max() <= 1 and (diff > 0).mean() < 1e-3


def test_ground_is_textured_not_flat() -> None:
    gray = frames(WorldParams.clean(), 2, [Pose.from_cli(30, 30, 4, 0)])[0].astype(float)
    # Away from the pad: brightness varies at fine and coarse scales.
    assert gray.std() > 6.0
    fine = gray - cv2.GaussianBlur(gray, (0, 0), 4)
    assert fine.std() > 1.5
    flat = frames(WorldParams.clean(ground_texture=False), 2, [Pose.from_cli(30, 30, 4, 0)])[0]
    assert flat.std() < 0.5


def test_levels_agree_across_a_mip_switch() -> None:
    # Levels switch where the nadir ground sample (camera height / 640 px) crosses
    # finest * 2**(k + 0.5); either side of the switch to level 3 the scene must look the same.
    params = WorldParams.clean()
    switch_alt = params.finest_m_px * 2 ** 3.5 * 640 + 0.1
    camera = Camera(CameraParams(), World(params, seed=9))
    low, high = switch_alt - 0.15, switch_alt + 0.15
    a = camera.render_gray(Pose.from_cli(20, -10, low, 0)).astype(float)
    b = camera.render_gray(Pose.from_cli(20, -10, high, 0)).astype(float)
    s = (low - 0.1) / (high - 0.1)  # b sees the same ground smaller, about the image centre
    b_to_a = cv2.warpAffine(b, np.array([[s, 0, 639.5 * (1 - s)], [0, s, 359.5 * (1 - s)]]),
                            (1280, 720), flags=cv2.WARP_INVERSE_MAP | cv2.INTER_LINEAR)
    inner = (slice(60, 660), slice(100, 1180))
    assert abs(a[inner].mean() - b_to_a[inner].mean()) < 1.0
    # Only the finest octave comes or goes with the level (mip-mapping); the rest is shared.
    assert np.corrcoef(a[inner].ravel(), b_to_a[inner].ravel())[0, 1] > 0.9
    smooth_a, smooth_b = (cv2.GaussianBlur(img, (0, 0), 3.0)[inner] for img in (a, b_to_a))
    assert np.corrcoef(smooth_a.ravel(), smooth_b.ravel())[0, 1] > 0.99


def test_distractors_are_dark_keep_off_the_pad_and_show_in_frames() -> None:
    params = replace(WorldParams.clean(), distractors=8, distractor_radius_m=10.0)
    world = World(params, seed=3)
    assert len(world.distractors) == 8
    sheet_half_diagonal = params.marker.sheet_side_m / math.sqrt(2)
    camera = Camera(CameraParams(mount_forward_m=0.0, mount_down_m=0.0), world)
    for d in world.distractors:
        assert math.hypot(d.north_m, d.east_m) > sheet_half_diagonal + d.radius_m
        gray = camera.render_gray(Pose.from_cli(d.north_m, d.east_m, 3.0, 0))
        # Discs, boxes and blobs are dark at their centre; a ring is dark on its band.
        probe = (d.north_m + d.size_a_m * math.cos(d.yaw_rad),
                 d.east_m + d.size_a_m * math.sin(d.yaw_rad)) if d.kind == "ring" else \
            (d.north_m, d.east_m)
        uv, _ = project_points(camera.params, CameraPose.of(camera.params, Pose.from_cli(
            d.north_m, d.east_m, 3.0, 0)), np.array([[probe[0], probe[1], 0.0]]))
        col, row = np.round(uv[0]).astype(int)
        assert gray[row, col] < 70, d


def _brightness_at(params: WorldParams, seed: int, north: float, east: float) -> float:
    camera = Camera(CameraParams(mount_forward_m=0.0, mount_down_m=0.0), World(params, seed))
    return float(camera.render_gray(Pose.from_cli(north, east, 3.0, 0))[350:370, 630:650].mean())


def test_shadows_darken_by_their_strength() -> None:
    lit = replace(WorldParams.clean(), shadows=1, shadow_strength=0.0)
    shaded = replace(lit, shadow_strength=0.5)
    shadow = World(shaded, seed=6).shadows[0]
    ratio = (_brightness_at(shaded, 6, shadow.north_m, shadow.east_m)
             / _brightness_at(lit, 6, shadow.north_m, shadow.east_m))
    assert ratio == pytest.approx(1 - shadow.strength, abs=0.03)


def test_lighting_gradient_brightens_one_side() -> None:
    flat = WorldParams.clean(ground_texture=False)
    graded = replace(flat, lighting_gradient=0.4)
    world = World(graded, seed=2)
    c, s = math.cos(world._light_dir_rad), math.sin(world._light_dir_rad)
    bright = _brightness_at(graded, 2, 15 * c, 15 * s)
    dark = _brightness_at(graded, 2, -15 * c, -15 * s)
    plain = _brightness_at(flat, 2, 15 * c, 15 * s)
    assert bright / plain == pytest.approx(1 + 0.5 * 0.4 * 0.75, abs=0.02)
    assert dark / plain == pytest.approx(1 - 0.5 * 0.4 * 0.75, abs=0.02)


def test_noise_blur_and_vignetting_act_as_configured() -> None:
    pose = Pose.from_cli(12, 5, 5, 0)
    clean = frames(WorldParams.clean(), 1, [pose])[0].astype(float)
    noisy = frames(WorldParams.clean(noise_std=4.0), 1, [pose])[0].astype(float)
    assert (noisy - clean).mean() == pytest.approx(0.0, abs=0.1)
    assert (noisy - clean).std() == pytest.approx(4.0, rel=0.05)
    blurred = frames(WorldParams.clean(blur_sigma_px=2.0), 1, [pose])[0].astype(float)
    lap = lambda img: cv2.Laplacian(img, cv2.CV_64F).std()  # noqa: E731
    assert lap(blurred) < 0.5 * lap(clean)
    vignetted = frames(WorldParams.clean(vignetting=0.3), 1, [pose])[0].astype(float)
    assert vignetted[:40, :40].mean() / clean[:40, :40].mean() == pytest.approx(0.7, abs=0.03)
    assert vignetted[350:370, 630:650].mean() == pytest.approx(clean[350:370, 630:650].mean(),
                                                               abs=0.6)


def test_extreme_views_render() -> None:
    camera = Camera(CameraParams(), World(WorldParams.clean(), seed=0))
    high = camera.render_gray(Pose.from_cli(0, 0, 60, 0))
    truth = camera.ground_truth(Pose.from_cli(0, 0, 60, 0))
    assert truth is not None and high[int(359.5 + truth.y_px), 640] > 150  # the sheet
    far = camera.render(Pose.from_cli(500, -300, 4, 0))
    assert far.std() > 2.0
    upside_down = Camera(CameraParams(), World(WorldParams.clean())).render(
        Pose.from_cli(0, 0, 5, 0, roll_deg=180))
    assert np.abs(upside_down.reshape(-1, 3).mean(axis=0) - [236, 214, 196]).max() < 8
    # Rolled 60 degrees the horizon is in view; the near ground (right side) is still ground.
    steep = camera.render_gray(Pose.from_cli(0, 0, 3, 20, roll_deg=60))
    haze = round(0.114 * 150 + 0.587 * 160 + 0.299 * 158)
    assert np.mean(np.abs(steep[:, 900:].astype(int) - haze) > 3) > 0.9
    on_ground = camera.render_gray(Pose(down_m=0.2))
    assert not on_ground.any()


@pytest.mark.parametrize("bad", [dict(noise_std=-1.0), dict(vignetting=1.5),
                                 dict(distractors=-1), dict(pad_north_m=math.inf),
                                 dict(map_px=10)])
def test_bad_params_are_rejected(bad: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        WorldParams(**bad)  # type: ignore[arg-type]


def test_bad_distractors_are_rejected() -> None:
    with pytest.raises(ValueError):
        Distractor("star", 0.0, 0.0, 0.0, 0.3, 0.1, 0.1)
    with pytest.raises(ValueError):
        Distractor("disc", 0.0, 0.0, 0.0, -0.3, 0.0, 0.1)


def test_render_cli_writes_the_frame_and_prints_ground_truth(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "frame.png"
    assert main(["render", "--x", "0.5", "--y", "-1", "--alt", "7", "--yaw", "90",
                 "--roll", "3", "--clean", "--out", str(out)]) == 0
    frame = cv2.imread(str(out))
    assert frame.shape == (720, 1280, 3)
    printed = capsys.readouterr().out
    expected = Camera(CameraParams(), World(WorldParams.clean())).ground_truth(
        Pose.from_cli(0.5, -1, 7, 90, 3, 0))
    assert expected is not None and f"x_px {expected.x_px:.2f}" in printed
    assert main(["render", "--gray", "--out", str(tmp_path / "g.png")]) == 0
    assert cv2.imread(str(tmp_path / "g.png"), cv2.IMREAD_UNCHANGED).ndim == 2
    assert main(["render", "--alt", "0", "--out", str(out)]) == 2
    assert main(["render", "--out", str(tmp_path / "frame.nope")]) == 2
