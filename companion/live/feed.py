"""The trial's side of the live view: takes frames and samples from the control loop without
waiting, and publishes at most ``rate_hz`` of them from a thread of its own.

The control loop pays for one frame copy per published frame (about 0.1 ms at 1280x720) and
nothing else, and no frame is made while no page is watching. The detector's overlay (the
project's own detector on the frame the DUT received, docs/recording.md), the scaling and the
JPEG are made in the feed's thread.
"""

from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING

import cv2
import numpy as np

from companion.live.messages import (BEGIN, END, FRAME, PHASE, SAMPLE, LiveSample, PadView,
                                     ViewMessage, ViewSink)

if TYPE_CHECKING:
    from zynq.ps import MarkerDetector

log = logging.getLogger(__name__)

FEED_RATE_HZ = 15.0
PAGE_WIDTH_PX = 640  # the page's image: half the camera's 1280 px, a quarter of the bytes
JPEG_QUALITY = 80


class LiveFeed:
    def __init__(self, sink: ViewSink, trial: str, pad: PadView,
                 rate_hz: float = FEED_RATE_HZ) -> None:
        from zynq.ps import MarkerDetector

        self._sink = sink
        self._trial = trial
        self._period_s = 1.0 / rate_hz
        self._detector = MarkerDetector()
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._frame: tuple[np.ndarray, float, tuple[int, int]] | None = None
        self._next_frame_s = 0.0
        self._sample: LiveSample | None = None
        self._closed = False
        self._send(BEGIN, pad)
        self._thread = threading.Thread(target=self._run, name="live-feed", daemon=True)
        self._thread.start()

    # --- the control loop's calls: none of them waits ---------------------------------

    def phase(self, text: str) -> None:
        self._send(PHASE, text)

    def frame(self, image: np.ndarray, altitude_m: float, sizes_px: tuple[int, int]) -> None:
        """The frame the DUT receives now (copied only when the feed will publish it: at its
        rate, while a page is watching)."""
        now = time.monotonic()
        if now < self._next_frame_s or not self._sink.watched():
            return
        # on a schedule, not "a period after the last": at 25 frames/s that would give 12.5
        self._next_frame_s = max(self._next_frame_s + self._period_s, now - self._period_s)
        with self._lock:
            self._frame = (image.copy(), altitude_m, sizes_px)
        self._wake.set()

    def sample(self, sample: LiveSample) -> None:
        with self._lock:
            self._sample = sample

    def close(self, outcome: str) -> None:
        """Publish what is left, then the outcome; stop the thread."""
        self._closed = True
        self._wake.set()
        self._thread.join(timeout=2.0)
        self._publish_sample()
        self._send(END, outcome)

    # --- the feed's thread ------------------------------------------------------------

    def _run(self) -> None:
        while not self._closed:
            self._wake.wait(self._period_s)
            self._wake.clear()
            try:
                self._publish_sample()
                self._publish_frame()
            except Exception:
                log.exception("live view: publishing failed; the landing goes on")
                return

    def _publish_sample(self) -> None:
        with self._lock:
            sample, self._sample = self._sample, None
        if sample is not None:
            self._send(SAMPLE, sample)

    def _publish_frame(self) -> None:
        with self._lock:
            taken, self._frame = self._frame, None
        if taken is not None:
            self._send(FRAME, overlay_jpeg(self._detector, *taken))

    def _send(self, kind: str, payload: object) -> None:
        self._sink.publish(ViewMessage(self._trial, kind, payload))


def overlay_jpeg(detector: MarkerDetector, image: np.ndarray, altitude_m: float,
                 sizes_px: tuple[int, int]) -> bytes:
    """The page's picture of ``image``: the detector's overlay, scaled to the page, as JPEG."""
    from zynq.ps.overlay import draw_overlay

    drawn = draw_overlay(image, detector.detect(image, *sizes_px), altitude_m)
    scale = PAGE_WIDTH_PX / drawn.shape[1]
    if scale < 1.0:
        drawn = cv2.resize(drawn, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", drawn, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise RuntimeError("OpenCV could not encode the frame as JPEG")
    return data.tobytes()
