"""One trial's recording folder (docs/recording.md):

- ``mavlink.tlog``: every MAVLink packet both ways, with its time (pymavlink backend);
- ``serial.cap``: both directions of the DUT's line, timed (``hil-landing decode`` reads it);
- ``frames/NNNNNN.png`` and ``frames.csv``: the frames the DUT received and what they show;
- ``result.json``: the trial's result, as ``land`` prints it;
- ``recording.json``: how it was recorded (lockstep or real time, the rig's links).

Every file is flushed as it goes, so a trial that fails or is interrupted leaves a recording
of everything up to that moment (``result.json`` is written in the session's ``finally``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from companion.clock import Clock
from companion.recording.frames import FrameRecorder
from companion.recording.tlog import TlogWriter
from protocol.timed_capture import TimedCaptureWriter
from sitl.pose import Pose

META = "recording.json"
TLOG = "mavlink.tlog"
SERIAL_CAPTURE = "serial.cap"
RESULT = "result.json"


class Recording:
    def __init__(self, folder: Path, clock: Clock, *, frames: bool = True,
                 meta: dict | None = None) -> None:
        self.folder = folder
        self._clock = clock
        (folder / META).write_text(json.dumps({"format": 1, "frames": frames, **(meta or {})},
                                              indent=1) + "\n")
        self._t0 = clock.now()  # every file's times count from here (tlog: Unix time then)
        self.tlog = TlogWriter(open(folder / TLOG, "wb"), time.time())
        self.serial = TimedCaptureWriter(open(folder / SERIAL_CAPTURE, "wb"))
        self.frames = FrameRecorder(folder, save_images=frames)
        self.closed = False  # then the links' last words (closing them) are not recorded

    def mavlink(self, packet: bytes) -> None:
        """One MAVLink packet, either way, now."""
        if not self.closed:
            self.tlog.write(self._clock.now() - self._t0, packet)

    def serial_chunk(self, sender: str, data: bytes) -> None:
        """Bytes that crossed the DUT's line now; ``sender`` is "pc" or "dut"."""
        if data and not self.closed:
            self.serial.write(self._clock.now() - self._t0, sender, data)

    def frame(self, frame_id: int, now: float, pose: Pose, altitude_m: float,
              sizes_px: tuple[int, int], image: np.ndarray | None) -> None:
        """Frame ``frame_id``, rendered at clock time ``now`` from ``pose``, and the altitude
        and sizes the PC answers its requests with."""
        if not self.closed:
            self.frames.frame(frame_id, now - self._t0, pose, altitude_m, sizes_px, image, now)

    def write_result(self, result: dict) -> None:
        tmp = self.folder / (RESULT + ".tmp")
        tmp.write_text(json.dumps(result, indent=1) + "\n")
        tmp.replace(self.folder / RESULT)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        self.frames.close()
        self.serial.close()
        self.tlog.close()


def check_record_folder(folder: str | Path) -> Path:
    """``folder`` as a path, if a recording may go there (new, or an empty folder)."""
    path = Path(folder)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise ValueError(f"--record {folder}: already exists and is not an empty folder; "
                         "choose another")
    return path


@contextmanager
def open_recording(folder: str | Path, clock: Clock, *, frames: bool = True,
                   meta: dict | None = None) -> Iterator[Recording]:
    """A recording into ``folder``, which must not exist yet or be empty (a recording is
    never overwritten silently)."""
    path = check_record_folder(folder)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OSError(f"--record {folder}: cannot create it: {exc.strerror or exc}") from None
    recording = Recording(path, clock, frames=frames, meta=meta)
    try:
        yield recording
    finally:
        recording.close()
