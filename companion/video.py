"""The companion's video link to the DUT: the camera as frame source, and where frames go.

- :class:`CameraFeed`: the simulated downward camera rendering at the vehicle's pose.
- Sinks (each has ``send(VideoFrame)`` and ``close()``, like the twin's transport):
  the twin's transport (:class:`zynq.video.UnixFrameSender`, or the in-process twin itself),
  :class:`VideoRecorder` (a video file), :class:`DisplayOutput` (full screen on a chosen display:
  the HDMI cable into a real board), and :class:`VideoFanout` to feed several at once.

:class:`companion.dut_link.DutLink` sends each frame to its sink; so a landing against the twin
that is also recorded uses ``VideoFanout([sender, VideoRecorder("run.mp4")])`` as that sink.

The display uses tkinter (Python's standard Tk binding; opencv-python-headless has no GUI). It
needs a running X server: on a machine without one (no ``DISPLAY``) it fails at once with
:class:`DisplayUnavailableError`, a one-line message.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from zynq.video import FrameSink, VideoError, VideoFrame

if TYPE_CHECKING:
    from sitl.camera import Camera
    from sitl.pose import Pose

logger = logging.getLogger(__name__)

# Codec by file extension: both are in the FFmpeg that OpenCV's wheels bundle.
FOURCC_BY_SUFFIX = {".mp4": "mp4v", ".m4v": "mp4v", ".mov": "mp4v", ".avi": "MJPG"}


class DisplayUnavailableError(VideoError):
    """No display to show frames on (headless machine, unknown display, no tkinter)."""


class CameraFeed:
    """Frames of ``camera`` (a :class:`sitl.camera.Camera`) at a pose; grey is ~3x cheaper."""

    def __init__(self, camera: Camera, grey: bool = True) -> None:
        self.camera = camera
        self.grey = grey

    def render(self, pose: Pose) -> np.ndarray:
        return self.camera.render_gray(pose) if self.grey else self.camera.render(pose)


class VideoFanout:
    """One sink that forwards every frame to several (the DUT's input, a recorder, a display)."""

    def __init__(self, sinks: Sequence[FrameSink]) -> None:
        self.sinks = list(sinks)

    def send(self, frame: VideoFrame) -> None:
        for sink in self.sinks:
            sink.send(frame)

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()


class VideoRecorder:
    """Writes frames to a video file (``.mp4``/``.m4v``/``.mov``: mp4v; ``.avi``: MJPG).

    The file opens with the first frame, whose size it takes; grey frames are stored as BGR.
    ``fps`` is the playback rate written in the file (the rate frames are sent at, for real time).
    """

    def __init__(self, path: str | os.PathLike, fps: float = 30.0) -> None:
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in FOURCC_BY_SUFFIX:
            raise ValueError(f"video file must end in one of {sorted(FOURCC_BY_SUFFIX)}, "
                             f"got {self.path.name!r}")
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        self.fps = fps
        self.fourcc = FOURCC_BY_SUFFIX[suffix]
        self.frames_written = 0
        self._writer = None
        self._size: tuple[int, int] | None = None

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, frame: VideoFrame) -> None:
        import cv2

        height, width = frame.image.shape[:2]
        if self._writer is None:
            writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*self.fourcc),
                                     self.fps, (width, height))
            if not writer.isOpened():
                raise VideoError(f"cannot write video file {self.path} ({self.fourcc})")
            self._writer, self._size = writer, (width, height)
            logger.info("recording %dx%d at %g fps to %s", width, height, self.fps, self.path)
        elif (width, height) != self._size:
            raise VideoError(f"frame {frame.frame_id} is {width}x{height}, the recording "
                             f"{self._size[0]}x{self._size[1]}")
        image = frame.image if frame.image.ndim == 3 else cv2.cvtColor(frame.image,
                                                                      cv2.COLOR_GRAY2BGR)
        self._writer.write(image)
        self.frames_written += 1

    def close(self) -> None:
        if self._writer is not None:
            self._writer.release()
            self._writer = None


class DisplayOutput:
    """Frames full screen on a chosen display, for the HDMI input of a real board.

    ``display``: the X display (``":0"``, ``":0.1"`` for a second X screen); None means
    ``$DISPLAY``. ``origin``: a point on the monitor to use when one X screen spans several
    (``(1920, 0)`` for the one right of a 1920-wide primary); the window goes full screen on the
    monitor that holds it. Frames are shown 1:1, centred on black: set that output's mode to the
    board's input resolution (e.g. ``xrandr --output HDMI-1 --mode 1280x720``). Closing the window
    or pressing Escape ends the output; the next ``send`` then raises :class:`VideoError`.
    """

    def __init__(self, display: str | None = None, origin: tuple[int, int] = (0, 0)) -> None:
        self.display = display
        self.origin = origin
        self._root = None
        self._label = None
        self._photo = None

    def __enter__(self) -> DisplayOutput:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open(self) -> None:
        """Open the full-screen window (again after a close; nothing if already open)."""
        if self._root is not None:
            return
        name = self.display or os.environ.get("DISPLAY")
        if not name:
            raise DisplayUnavailableError(
                "no display to show frames on: DISPLAY is not set (headless machine); the "
                "board takes its frames from this PC's video output (xvfb-run for a dry run)")
        try:
            import tkinter
        except ImportError as exc:
            raise DisplayUnavailableError(
                "the display output needs tkinter (Debian/Ubuntu: apt install python3-tk)"
            ) from exc
        try:
            root = tkinter.Tk(screenName=name, className="hil-landing")
        except tkinter.TclError as exc:
            raise DisplayUnavailableError(f"cannot open display {name}: {exc}") from exc
        root.configure(background="black", cursor="none")
        root.geometry(f"+{self.origin[0]}+{self.origin[1]}")
        root.attributes("-fullscreen", True)
        root.protocol("WM_DELETE_WINDOW", self.close)
        root.bind("<Escape>", lambda _event: self.close())
        label = tkinter.Label(root, background="black", borderwidth=0)
        label.pack(expand=True, fill="both")
        root.update()
        self._root, self._label = root, label
        logger.info("display output on %s at %s", name, self.origin)

    @property
    def is_open(self) -> bool:
        return self._root is not None

    def send(self, frame: VideoFrame) -> None:
        import tkinter

        if self._root is None:
            raise VideoError("display output is closed")
        photo = tkinter.PhotoImage(master=self._root, data=_netpbm(frame.image), format="PPM")
        self._label.configure(image=photo)
        self._photo = photo  # Tk shows the image only while Python holds a reference
        self._root.update()  # draw now and handle events (Escape, close), no mainloop needed

    def close(self) -> None:
        if self._root is not None:
            root, self._root = self._root, None
            root.destroy()


def _netpbm(image: np.ndarray) -> bytes:
    """Binary PGM (grey) or PPM (BGR -> RGB) bytes, which Tk's photo image reads directly."""
    height, width = image.shape[:2]
    if image.ndim == 2:
        return b"P5 %d %d 255\n" % (width, height) + np.ascontiguousarray(image).tobytes()
    rgb = np.ascontiguousarray(image[:, :, ::-1])
    return b"P6 %d %d 255\n" % (width, height) + rgb.tobytes()


def open_display_output(display: str | None = None, origin: tuple[int, int] = (0, 0)
                        ) -> DisplayOutput:
    """A :class:`DisplayOutput`, already open (DisplayUnavailableError on a headless machine)."""
    output = DisplayOutput(display, origin)
    output.open()
    return output
