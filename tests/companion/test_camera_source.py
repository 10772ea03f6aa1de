"""Frames from a real camera through OpenCV, with a video file as the capture source."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.camera_source import CameraError, CaptureCamera
from companion.rig import RigConfig, open_rig
from sitl.camera import Camera, CameraParams
from sitl.pose import Pose
from sitl.world import World, WorldParams

ALTITUDE_M = 6.0


def _write_video(path: Path, frames: list[np.ndarray], fps: float = 25.0) -> Path:
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (width, height))
    assert writer.isOpened(), "OpenCV has no MJPG writer here"
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    writer.release()
    return path


@pytest.fixture(scope="module")
def pad_frames() -> list[np.ndarray]:
    """What a downward camera sees 2 m north of the pad, facing north, at 6 m."""
    camera = Camera(CameraParams(), World(WorldParams.clean(), seed=np.random.default_rng(1)))
    pose = Pose(north_m=2.0, east_m=0.0, down_m=-ALTITUDE_M)
    return [camera.render_gray(pose) for _ in range(5)]


def test_frames_come_back_grey_at_the_duts_size(tmp_path: Path, pad_frames) -> None:
    video = _write_video(tmp_path / "pad.avi", pad_frames)
    with CaptureCamera(str(video)) as camera:
        frames = [camera.read_gray() for _ in range(len(pad_frames))]
        with pytest.raises(CameraError, match="gave no frame after 5"):
            camera.read_gray()
    for got, sent in zip(frames, pad_frames):
        assert got.shape == (720, 1280) and got.dtype == np.uint8
        # MJPG is lossy: close to the rendered frame, far from any other image
        assert np.mean(np.abs(got.astype(int) - sent.astype(int))) < 4.0


def test_other_sizes_are_resized_with_one_warning(tmp_path: Path, pad_frames, caplog) -> None:
    small = [cv2.resize(f, (640, 360), interpolation=cv2.INTER_AREA) for f in pad_frames[:2]]
    video = _write_video(tmp_path / "small.avi", small)
    with caplog.at_level(logging.WARNING, logger="companion.camera_source"):
        with CaptureCamera(str(video)) as camera:
            shapes = {camera.read_gray().shape for _ in range(2)}
    assert shapes == {(720, 1280)}
    assert sum("resizing to 1280x720" in r.message for r in caplog.records) == 1


def test_the_twin_finds_the_pad_in_camera_frames(tmp_path: Path, pad_frames) -> None:
    """The real-camera path end to end: file -> capture -> DUT -> a setpoint toward the pad."""
    from companion.dut_link import open_in_process_twin

    video = _write_video(tmp_path / "pad.avi", pad_frames)
    with CaptureCamera(str(video)) as camera, open_in_process_twin() as dut:
        dut.start()
        replies = [dut.exchange(camera.read_gray(), 0.04 * i, ALTITUDE_M) for i in range(4)]
    moving = [r for r in replies if r.vx_m_s is not None]
    assert moving, f"no velocity setpoint in {replies}"
    assert moving[-1].vx_m_s < 0   # the pad is behind (south of) a north-facing vehicle


def test_a_missing_device_is_a_clear_error() -> None:
    with pytest.raises(CameraError, match="cannot open camera '/dev/video-none'"):
        CaptureCamera("/dev/video-none").open()
    with pytest.raises(CameraError, match="is not open"):
        CaptureCamera("/dev/video-none").read_gray()


def test_the_rig_takes_frames_from_the_camera(tmp_path: Path, pad_frames) -> None:
    video = _write_video(tmp_path / "pad.avi", pad_frames[:1])
    with open_rig(RigConfig(camera=str(video))) as rig:
        assert rig.capture is not None
        assert rig.capture.read_gray().shape == (720, 1280)
    with pytest.raises(CameraError, match="is not open"):  # released with the rig
        rig.capture.read_gray()
