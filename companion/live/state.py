"""What the live page shows, kept for its server: one trial at a time, the newest frame, and a
numbered list of recent samples the page asks for by number (so it never misses or repeats one).
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import asdict

from companion.live.messages import (BEGIN, END, FRAME, PHASE, SAMPLE, LiveSample, ViewMessage)

KEEP_SAMPLES = 1200  # 80 s at the feed's 15 Hz: the page's rolling plots show the last 30 s
QUIET_S = 2.0  # a trial silent this long gives the view up to another (a campaign's workers)
WATCHED_S = 3.0  # a page that asked within this long is watching (it polls at least each 1 s)


class LiveState:
    """Thread-safe: trials publish into it (:meth:`publish`), the server reads it
    (:meth:`snapshot`, :meth:`frame`). It follows one trial; another one's messages are taken
    once that trial has ended or fallen silent."""

    def __init__(self, title: str = "landing") -> None:
        self.title = title
        self._lock = threading.Condition()
        self._trial: str | None = None
        self._heard_s = 0.0
        self._generation = 0  # +1 for each trial followed: the page clears its plots
        self._pad: dict | None = None
        self._phase = "waiting for a trial"
        self._outcome: str | None = None
        self._samples: deque[tuple[int, dict]] = deque(maxlen=KEEP_SAMPLES)
        self._seq = 0
        self._version = 0  # +1 for every message taken: what a waiting page waits for
        self._served: int | None = None  # the version a page last fetched (None: no page yet)
        self._jpeg: bytes | None = None
        self._frame_seq = 0
        self.frames_published = 0
        self._asked_s = -math.inf  # when a page last asked for anything

    def publish(self, message: ViewMessage) -> None:
        with self._lock:
            now = time.monotonic()
            if message.trial != self._trial:
                if self._trial is not None and self._outcome is None and now - self._heard_s < QUIET_S:
                    return  # the trial on show is still flying
                self._follow(message.trial)
            self._heard_s = now
            if message.kind == BEGIN:
                self._pad = asdict(message.payload)
            elif message.kind == PHASE:
                self._phase = str(message.payload)
            elif message.kind == SAMPLE:
                sample: LiveSample = message.payload  # type: ignore[assignment]
                self._seq += 1
                self._samples.append((self._seq, sample.as_dict()))
            elif message.kind == FRAME:
                self._jpeg = bytes(message.payload)  # type: ignore[arg-type]
                self._frame_seq += 1
                self.frames_published += 1
            elif message.kind == END:
                self._outcome = str(message.payload)
                self._phase = f"ended: {self._outcome}"
            self._version += 1
            self._lock.notify_all()

    def _follow(self, trial: str) -> None:
        self._trial, self._generation = trial, self._generation + 1
        self._pad, self._outcome, self._phase = None, None, "starting"
        self._samples.clear()
        self._jpeg = None

    def snapshot(self, since: int, version: int = -1, wait_s: float = 0.0) -> dict:
        """The page's state: the samples numbered above ``since``, the trial, its phase and
        pad, and the newest frame's number; first waiting up to ``wait_s`` for anything newer
        than ``version`` (the ``version`` of the page's last snapshot)."""
        with self._lock:
            if wait_s > 0 and self._version <= version:
                self._lock.wait_for(lambda: self._version > version, timeout=wait_s)
            self._served, self._asked_s = self._version, time.monotonic()
            self._lock.notify_all()
            samples = [s for n, s in self._samples if n > since]
            return {"title": self.title, "trial": self._trial, "generation": self._generation,
                    "phase": self._phase, "outcome": self._outcome, "pad": self._pad,
                    "seq": self._seq, "version": self._version, "samples": samples,
                    "frame_seq": self._frame_seq}

    def wait_until_seen(self, timeout_s: float) -> bool:
        """Wait (up to ``timeout_s``) until a page that is watching has fetched everything, so
        it shows how the trial ended before the server goes; False at once if no page ever
        asked."""
        with self._lock:
            if self._served is None:
                return False
            return self._lock.wait_for(lambda: self._served == self._version, timeout=timeout_s)

    def frame(self) -> tuple[int, bytes | None]:
        """The newest frame's number and JPEG (None before the first)."""
        with self._lock:
            self._asked_s = time.monotonic()
            return self._frame_seq, self._jpeg

    def watched(self) -> bool:
        """Whether a page has asked for anything lately (else no frame need be made)."""
        return time.monotonic() - self._asked_s < WATCHED_S
