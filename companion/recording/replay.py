"""Open-loop replay of a recording into a DUT (`hil-landing replay DIR`, docs/recording.md).

The recorded frames go to the DUT in order, each with the altitude and expected sizes the PC
answered with, and each reply is compared with the one recorded for that frame: how a user checks
a new bitstream or firmware against a recording of the old one. Lockstep recordings only: there
the DUT answered every frame, in order; in real time it skips to the newest frame, and which
frame a reply answered depends on timing.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import numpy as np

from companion.recording.recording import META, SERIAL_CAPTURE
from protocol.messages import Land, VelocitySetpoint, YawRateSetpoint
from protocol.timed_capture import read_timed_capture

if TYPE_CHECKING:
    from zynq.controller import ControllerConfig

FRAMES_CSV = "frames.csv"


@dataclass(frozen=True, slots=True)
class Reply:
    """One answer of the DUT to one frame: a setpoint (``v:`` + ``y:``) or ``l:``."""

    land: bool
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    vz_m_s: float = 0.0
    yaw_rate_deg_s: float = 0.0

    def difference(self, other: Reply) -> float:
        """The largest difference of any field (inf when one lands and the other does not)."""
        if self.land != other.land:
            return math.inf
        return max(abs(self.vx_m_s - other.vx_m_s), abs(self.vy_m_s - other.vy_m_s),
                   abs(self.vz_m_s - other.vz_m_s), abs(self.yaw_rate_deg_s - other.yaw_rate_deg_s))

    def __str__(self) -> str:
        if self.land:
            return "l:"
        return (f"v:{self.vx_m_s:.3f},{self.vy_m_s:.3f},{self.vz_m_s:.3f} "
                f"y:{self.yaw_rate_deg_s:.2f}")


@dataclass(frozen=True, slots=True)
class RecordedFrame:
    frame_id: int
    t_s: float          # the time the frame was given to the DUT with (its clock)
    altitude_m: float
    sizes_px: tuple[int, int]
    image: Path


@dataclass
class ReplaySummary:
    frames: int = 0
    identical: int = 0
    within_tolerance: int = 0
    divergent: int = 0
    first_divergence: dict | None = None

    @property
    def matched(self) -> bool:
        return self.divergent == 0

    def as_dict(self) -> dict:
        return {"frames": self.frames, "identical": self.identical,
                "within_tolerance": self.within_tolerance, "divergent": self.divergent,
                "first_divergence": self.first_divergence}


class RecordingError(ValueError):
    """A folder that is not a replayable recording (the message says what is missing)."""


def load_recording(folder: str | Path) -> tuple[list[RecordedFrame], list[Reply]]:
    """The frames of a lockstep recording with their images, and the replies recorded."""
    path = Path(folder)
    meta_path = path / META
    if not meta_path.is_file():
        raise RecordingError(f"{folder} is not a recording (no {META}; `land --record DIR` "
                             "makes one)")
    meta = json.loads(meta_path.read_text())
    if not meta.get("lockstep"):
        raise RecordingError(f"{folder} was recorded in real time, where the DUT skips to the "
                             "newest frame: only lockstep recordings (the built-in vehicle) "
                             "replay frame by frame")
    if not meta.get("frames"):
        raise RecordingError(f"{folder} holds no frame images (recorded with "
                             "--record-no-images, or by a campaign): nothing to replay")
    with (path / FRAMES_CSV).open(newline="") as handle:
        frames = [RecordedFrame(int(row["frame"]), float(row["dut_time_s"]),
                                float(row["altitude_sent_m"]),
                                (int(row["ring_px"]), int(row["square_px"])),
                                path / row["image"]) for row in csv.DictReader(handle)]
    with (path / SERIAL_CAPTURE).open("rb") as stream:
        replies = [reply for _, reply in recorded_replies(stream)]
    return frames, replies


def recorded_replies(stream: BinaryIO) -> Iterator[tuple[float, Reply]]:
    """The DUT's replies in a timed capture, in order, with the time each was complete."""
    from protocol.decoding import DutLineDecoder

    decoder, velocity = DutLineDecoder(), None
    for chunk in read_timed_capture(stream):
        if chunk.sender != "dut":
            continue
        for message in decoder.feed(chunk.data):
            if isinstance(message, VelocitySetpoint):
                velocity = message
            elif isinstance(message, YawRateSetpoint) and velocity is not None:
                yield chunk.t_s, Reply(False, velocity.vx_m_s, velocity.vy_m_s, velocity.vz_m_s,
                                       message.yaw_rate_deg_s)
                velocity = None
            elif isinstance(message, Land):
                yield chunk.t_s, Reply(True)


def replay(frames: list[RecordedFrame], recorded: list[Reply],
           exchange: Callable[[np.ndarray, float, float, tuple[int, int]], Reply],
           tolerance: float = 0.0,
           progress: Callable[[int, int], None] | None = None) -> ReplaySummary:
    """Send each frame through ``exchange(image, t_s, altitude_m, sizes_px) -> Reply`` and
    compare with the recorded reply; stops after the DUT lands (or after the recorded land)."""
    import cv2

    summary = ReplaySummary()
    for index, (frame, expected) in enumerate(zip(frames, recorded)):
        image = cv2.imread(str(frame.image), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise RecordingError(f"cannot read frame {frame.frame_id} ({frame.image})")
        got = exchange(image, frame.t_s, frame.altitude_m, frame.sizes_px)
        summary.frames += 1
        difference = got.difference(expected)
        if difference == 0.0:
            summary.identical += 1
        elif difference <= tolerance:
            summary.within_tolerance += 1
        else:
            summary.divergent += 1
            if summary.first_divergence is None:
                summary.first_divergence = {"frame": frame.frame_id, "t_s": frame.t_s,
                                            "recorded": str(expected), "replayed": str(got)}
        if progress:
            progress(index + 1, len(frames))
        if got.land or expected.land:
            break
    return summary


@contextmanager
def open_replay_dut(dut: str, controller: list[str] | None = None
                    ) -> Iterator[Callable[[np.ndarray, float, float, tuple[int, int]], Reply]]:
    """A started lockstep DUT (``twin``, ``twin-pty`` or a serial URL) as an ``exchange``
    function for :func:`replay`; ``controller``: NAME=VALUE changes to the twin's settings."""
    from companion.dut_link import TwinProcess, open_in_process_twin, open_serial_dut
    from zynq.video import FrameMode

    config = controller_config(controller or [])
    if config is not None and dut != "twin":
        raise ValueError("--controller changes the in-process twin's settings: use --dut twin")
    sizes: list[tuple[int, int]] = [(0, 0)]

    def figures(altitude_m: float) -> tuple[int, int]:
        return sizes[0]  # what was answered to this frame's f:, as recorded

    with ExitStack() as stack:
        if dut == "twin":
            link = stack.enter_context(open_in_process_twin(FrameMode.EVERY, controller=config,
                                                            figures=figures))
        elif dut == "twin-pty":
            link = stack.enter_context(TwinProcess(lockstep=True)).link
        else:
            from companion.video import DisplayOutput

            display = DisplayOutput()
            link = stack.enter_context(open_serial_dut(dut, display, figures=figures))
            display.open()
        link.start()

        def exchange(image: np.ndarray, t_s: float, altitude_m: float,
                     sizes_px: tuple[int, int]) -> Reply:
            sizes[0] = sizes_px
            reply = link.exchange(image, t_s, altitude_m)
            return Reply(reply.land, reply.vx_m_s, reply.vy_m_s, reply.vz_m_s,
                         reply.yaw_rate_deg_s)

        yield exchange
        if link.running:
            link.stop(timeout_s=1.0)


def controller_config(changes: list[str]) -> "ControllerConfig | None":
    """The twin's ControllerConfig with NAME=VALUE changes (None when there are none); an
    unknown name or a bad value is a ValueError naming it."""
    from zynq.controller import controller_config as with_changes

    if not changes:
        return None
    values: dict[str, object] = {}
    for change in changes:
        name, sep, text = change.partition("=")
        if not sep:
            raise ValueError(f"--controller {change!r}: expected NAME=VALUE with a setting of "
                             "docs/controller.md")
        try:
            values[name] = int(text) if text.strip().lstrip("+-").isdigit() else float(text)
        except ValueError:
            raise ValueError(f"--controller {change!r}: {text!r} is not a number") from None
    try:
        return with_changes(values)
    except ValueError as exc:
        raise ValueError(f"--controller: {exc}") from None
