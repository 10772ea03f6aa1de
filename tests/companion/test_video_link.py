"""The companion's video link: camera feed, recorder, fan-out, and the full-screen display."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from companion.video import (
    CameraFeed,
    DisplayOutput,
    DisplayUnavailableError,
    VideoFanout,
    VideoRecorder,
    open_display_output,
)
from sitl.camera import Camera, CameraParams
from sitl.pose import Pose
from sitl.world import World
from zynq.video import LocalFrameChannel, VideoError, VideoFrame


def test_camera_feed_renders_grey_or_colour() -> None:
    camera = Camera(CameraParams(width_px=320, height_px=180), World(seed=2))
    pose = Pose.from_cli(0.0, 0.0, 4.0, 0.0)
    grey, colour = CameraFeed(camera).render(pose), CameraFeed(camera, grey=False).render(pose)
    assert grey.shape == (180, 320) and colour.shape == (180, 320, 3)
    assert grey.dtype == colour.dtype == np.uint8
    # The pad is dark on a lighter sheet: the centre of a centred view is not uniform.
    assert grey[60:120, 120:200].std() > 10


@pytest.mark.parametrize("name", ["run.mp4", "run.avi"])
def test_recorder_writes_a_readable_video(tmp_path: Path, name: str) -> None:
    path = tmp_path / name
    levels = [20, 90, 160, 230, 60]
    with VideoRecorder(path, fps=25.0) as recorder:
        for i, level in enumerate(levels):
            image = np.full((96, 128), level, dtype=np.uint8)
            image[:, :16] = 255 - level  # some structure, so the codec has edges to keep
            recorder.send(VideoFrame(i, i / 25.0, image))
    assert recorder.frames_written == len(levels)
    capture = cv2.VideoCapture(str(path))
    assert capture.isOpened()
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(25.0, abs=0.5)
    read = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        read.append(image)
    capture.release()
    assert len(read) == len(levels)
    assert read[0].shape == (96, 128, 3)
    for image, level in zip(read, levels):
        assert abs(float(image[:, 32:].mean()) - level) < 6


def test_recorder_rejects_bad_names_and_size_changes(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="must end in"):
        VideoRecorder(tmp_path / "run.gif")
    with VideoRecorder(tmp_path / "run.avi") as recorder:
        recorder.send(VideoFrame(0, 0.0, np.zeros((10, 10), dtype=np.uint8)))
        with pytest.raises(VideoError, match="10x10"):
            recorder.send(VideoFrame(1, 0.0, np.zeros((12, 10), dtype=np.uint8)))


def test_recorder_into_a_missing_folder_fails_clearly(tmp_path: Path) -> None:
    recorder = VideoRecorder(tmp_path / "no" / "such" / "dir" / "run.avi")
    with pytest.raises(VideoError, match="cannot write video file"):
        recorder.send(VideoFrame(0, 0.0, np.zeros((10, 10), dtype=np.uint8)))


def test_fanout_feeds_every_sink(tmp_path: Path) -> None:
    channel = LocalFrameChannel()
    recorder = VideoRecorder(tmp_path / "copy.avi")
    fanout = VideoFanout([channel, recorder])
    frame = VideoFrame(3, 0.3, np.zeros((8, 8), dtype=np.uint8))
    fanout.send(frame)
    fanout.close()
    assert channel.receive() is frame and recorder.frames_written == 1


def test_headless_machine_gets_a_clear_one_line_error(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(DisplayUnavailableError, match="DISPLAY is not set") as caught:
        open_display_output()
    assert "\n" not in str(caught.value)


def test_unknown_display_gets_a_clear_error() -> None:
    with pytest.raises(DisplayUnavailableError, match="cannot open display :87"):
        DisplayOutput(display=":87").open()


DISPLAY_CHECK = """
import sys

import numpy as np
from PIL import ImageGrab

from companion.video import open_display_output
from zynq.video import VideoError, VideoFrame

display_name = sys.argv[1]
image = np.zeros((720, 1280, 3), dtype=np.uint8)
image[:, :640] = (255, 0, 0)        # BGR blue on the left
image[200:300, 900:1000] = (0, 200, 0)
with open_display_output(display=display_name) as display:
    display.send(VideoFrame(0, 0.0, np.full((720, 1280), 77, dtype=np.uint8)))
    display.send(VideoFrame(1, 0.0, image))
    shot = np.asarray(ImageGrab.grab(xdisplay=display_name))[:, :, :3]
assert shot.shape == (720, 1280, 3), shot.shape
assert np.array_equal(shot[:, :, ::-1], image), "screen differs from the frame"
assert not display.is_open
try:
    display.send(VideoFrame(2, 0.0, image))
except VideoError as exc:
    assert "closed" in str(exc)
else:
    raise AssertionError("a closed display accepted a frame")
print("display ok")
"""


def test_display_shows_the_frame_on_the_screen(xvfb: str, fresh_python) -> None:
    done = fresh_python(DISPLAY_CHECK, xvfb)
    assert done.returncode == 0 and "display ok" in done.stdout, done.stderr
