"""Frames from a real camera (``--camera /dev/video0``) through OpenCV, instead of the renderer.

On the vehicle the companion sends the DUT what the downward camera sees. Any source OpenCV's
``VideoCapture`` opens works: a V4L2 device path or index, a video file (the tests), a GStreamer
or RTSP URL. Frames are converted to grey and resized to the DUT's 1280x720 when the camera
delivers another size (a warning once: the expected pad sizes assume the paper's 90 degree
HFOV at 1280x720, so a camera with another field of view needs its own calibration).
"""

from __future__ import annotations

import logging

import numpy as np

from protocol.errors import HilLandingError

log = logging.getLogger(__name__)

FRAME_SIZE = (1280, 720)  # width, height the DUT expects


class CameraError(HilLandingError):
    """The camera cannot be opened, or stopped delivering frames."""


class CaptureCamera:
    """``with CaptureCamera("/dev/video0") as cam: frame = cam.read_gray()``."""

    def __init__(self, source: str, size: tuple[int, int] = FRAME_SIZE) -> None:
        if not source:
            raise ValueError("a camera source (device, index or file) is needed")
        self.source = source
        self.size = size
        self.frames = 0
        self._capture = None
        self._warned_size = False

    def open(self) -> None:
        import cv2

        target = int(self.source) if self.source.isdigit() else self.source
        capture = cv2.VideoCapture(target)
        if not capture.isOpened():
            raise CameraError(f"cannot open camera {self.source!r} (no such device or file, "
                              "or no OpenCV backend for it)")
        # Ask a real camera for the DUT's size and a one-frame buffer (fresh frames, low lag);
        # files and cameras that cannot comply ignore it.
        capture.set(cv2.CAP_PROP_FRAME_WIDTH, self.size[0])
        capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self.size[1])
        capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        self._capture = capture
        log.info("camera %s open", self.source)

    def read_gray(self) -> np.ndarray:
        """The next frame, grey, ``size[1]`` x ``size[0]`` uint8; CameraError when none comes."""
        import cv2

        if self._capture is None:
            raise CameraError(f"camera {self.source!r} is not open")
        ok, frame = self._capture.read()
        if not ok or frame is None:
            raise CameraError(f"camera {self.source!r} gave no frame after {self.frames} "
                              "(unplugged, or the end of a file)")
        gray = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        if (gray.shape[1], gray.shape[0]) != self.size:
            if not self._warned_size:
                log.warning("camera %s gives %dx%d frames; resizing to %dx%d", self.source,
                            gray.shape[1], gray.shape[0], *self.size)
                self._warned_size = True
            gray = cv2.resize(gray, self.size, interpolation=cv2.INTER_AREA)
        self.frames += 1
        return np.ascontiguousarray(gray)

    def close(self) -> None:
        if self._capture is not None:
            capture, self._capture = self._capture, None
            capture.release()

    def __enter__(self) -> "CaptureCamera":
        self.open()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
