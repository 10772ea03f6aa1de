"""The twin's firmware main loop as a pure state machine: PC bytes and frames in, bytes out.

No I/O and no clock: the caller (the ``hil-landing dut`` process, or the companion's in-process
adapter) moves bytes and frames, and the controller's time is the frame's timestamp.

The request/answer sequence, as the board runs it:

- ``T111`` -> ``t:1``. From idle it also resets the controller and starts waiting for a frame; a
  repeated ``T111`` while running (the PC retries until it reads ``t:1``) is acknowledged again
  and changes nothing else.
- ``T000`` -> ``t:0`` and idle: the cycle in progress and any waiting frame are dropped.
- While running, each processed frame is one cycle: ``a:``; once both ``Am`` and ``Ac`` have come
  after it, ``f:``; once both ``C`` and ``S`` have come after that, the detector and the controller
  run on that frame and the cycle ends with exactly one ``v:vx,vy,vz`` followed by one ``y:rate``,
  or with one ``l:``, after which the firmware is idle (frames are ignored until the next
  ``T111``). So replies map onto frames in order: the n-th ``a:`` after ``t:1`` starts the n-th
  processed frame's cycle, and the n-th ``v:``/``y:`` pair (or the ``l:``) ends it.
- Frames that arrive while a cycle runs wait: in ``FrameMode.EVERY`` (lockstep) all of them, in
  order, each processed exactly once; in ``FrameMode.LATEST`` (real time) only the newest, the
  replaced ones counted as dropped. The next cycle starts as soon as one ends. Frames that arrive
  while idle, and the one in progress when ``T000`` comes, are dropped (and counted).
- Answers that come unasked (an altitude before ``T111``, a repeated ``C``) are kept as the latest
  values but do not advance a cycle; noise on the line is skipped by the decoder and counted.
"""

from __future__ import annotations

import collections
import enum
import logging
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from protocol.decoding import PcFrameDecoder
from protocol.encoding import encode
from protocol.messages import (
    AltitudeCentimetres,
    AltitudeMetres,
    Land,
    NeedAltitude,
    NeedFigures,
    PcMessage,
    RingSize,
    SquareSize,
    Trigger,
    TriggerAck,
    VelocitySetpoint,
    YawRateSetpoint,
)
from zynq.measurement import PadDetector, PadMeasurement
from zynq.video import FrameMode, VideoFrame

if TYPE_CHECKING:
    from zynq.controller import ControllerConfig

logger = logging.getLogger(__name__)


class Command(Protocol):
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    yaw_rate_deg_s: float
    land: bool


class Controller(Protocol):
    """What the firmware needs of :class:`zynq.controller.LandingController`."""

    def reset(self) -> None: ...

    def update(self, measurement: PadMeasurement | None, altitude_m: float | None,
               t_s: float) -> Command: ...


class FirmwareState(enum.Enum):
    IDLE = "idle"                     # not triggered
    WAIT_FRAME = "wait_frame"         # triggered, no frame to process
    WAIT_ALTITUDE = "wait_altitude"   # sent a:, waiting for Am and Ac
    WAIT_FIGURES = "wait_figures"     # sent f:, waiting for C and S


@dataclass
class FirmwareStats:
    frames_processed: int = 0
    frames_dropped: int = 0      # replaced by a newer one (LATEST) or arrived while idle
    unsolicited: int = 0         # answers that came when no request was waiting for them
    landings: int = 0


class Firmware:
    """The DUT's main loop. Feed it with :meth:`on_serial` and :meth:`on_frame`; send what they return."""

    def __init__(self, detector: PadDetector, controller: Controller,
                 mode: FrameMode = FrameMode.LATEST) -> None:
        self._detector = detector
        self._controller = controller
        self._mode = mode
        self._decoder = PcFrameDecoder()
        self._state = FirmwareState.IDLE
        self._waiting: collections.deque[VideoFrame] = collections.deque()
        self._frame: VideoFrame | None = None  # the frame of the cycle in progress
        # Latest values received, and which of them came since the current request.
        self._values: dict[type, int] = {}
        self._fresh: set[type] = set()
        self._altitude_m = 0.0
        self.stats = FirmwareStats()

    @property
    def state(self) -> FirmwareState:
        return self._state

    @property
    def mode(self) -> FrameMode:
        return self._mode

    @property
    def waiting_frames(self) -> int:
        """Frames received and not yet started (the cycle in progress not included)."""
        return len(self._waiting)

    @property
    def decoder(self) -> PcFrameDecoder:
        """The PC-frame decoder, whose counters say how much noise the line carried."""
        return self._decoder

    def on_serial(self, data: bytes) -> bytes:
        """Bytes from the PC; returns the bytes to send back."""
        out = bytearray()
        for message in self._decoder.feed(data):
            out += self._on_message(message)
        return bytes(out)

    def on_frame(self, frame: VideoFrame) -> bytes:
        """A frame from the video input; returns the bytes to send (``a:`` if it starts a cycle)."""
        if self._state is FirmwareState.IDLE:
            self.stats.frames_dropped += 1
            return b""
        if self._mode is FrameMode.LATEST and self._waiting:
            self._waiting.clear()
            self.stats.frames_dropped += 1
        self._waiting.append(frame)
        return self._start_cycle() if self._state is FirmwareState.WAIT_FRAME else b""

    def _on_message(self, message: PcMessage) -> bytes:
        if isinstance(message, Trigger):
            return self._on_trigger(message.on)
        value = message.value_px if isinstance(message, (RingSize, SquareSize)) else message.value
        kind = type(message)
        self._values[kind] = value
        expected = {FirmwareState.WAIT_ALTITUDE: (AltitudeMetres, AltitudeCentimetres),
                    FirmwareState.WAIT_FIGURES: (RingSize, SquareSize)}.get(self._state, ())
        if kind not in expected:
            self.stats.unsolicited += 1
            logger.debug("unsolicited %s in state %s", message, self._state.value)
            return b""
        self._fresh.add(kind)
        if not self._fresh.issuperset(expected):
            return b""
        self._fresh.clear()
        if self._state is FirmwareState.WAIT_ALTITUDE:
            self._altitude_m = self._values[AltitudeMetres] + self._values[AltitudeCentimetres] / 100
            self._state = FirmwareState.WAIT_FIGURES
            return encode(NeedFigures())
        return self._finish_cycle()

    def _on_trigger(self, on: bool) -> bytes:
        if not on:
            if self._state is not FirmwareState.IDLE:
                logger.info("T000: stopped")
            self._go_idle()
            return encode(TriggerAck(False))
        if self._state is FirmwareState.IDLE:
            logger.info("T111: landing started")
            self._controller.reset()
            getattr(self._detector, "reset", lambda: None)()  # stateful detectors start afresh
            self._state = FirmwareState.WAIT_FRAME
        return encode(TriggerAck(True))

    def _start_cycle(self) -> bytes:
        if not self._waiting:
            self._state = FirmwareState.WAIT_FRAME
            return b""
        self._frame = self._waiting.popleft()
        self._fresh.clear()
        self._state = FirmwareState.WAIT_ALTITUDE
        return encode(NeedAltitude())

    def _finish_cycle(self) -> bytes:
        frame, self._frame = self._frame, None
        assert frame is not None  # a cycle in WAIT_FIGURES always has its frame
        measurement = self._detector.measure(frame.image, self._values[RingSize],
                                             self._values[SquareSize])
        command = self._controller.update(measurement, self._altitude_m, frame.t_s)
        self.stats.frames_processed += 1
        logger.log(5, "frame %d at %.3f s: %s -> %s", frame.frame_id, frame.t_s, measurement,
                   command)
        if command.land:
            logger.info("frame %d: land", frame.frame_id)
            self.stats.landings += 1
            self._go_idle()
            return encode(Land())
        reply = (encode(VelocitySetpoint(command.vx_m_s, command.vy_m_s, command.vz_m_s))
                 + encode(YawRateSetpoint(command.yaw_rate_deg_s)))
        return reply + self._start_cycle()

    def _go_idle(self) -> None:
        self.stats.frames_dropped += len(self._waiting) + (self._frame is not None)
        self._waiting.clear()
        self._frame = None
        self._fresh.clear()
        self._state = FirmwareState.IDLE


def default_firmware(mode: FrameMode = FrameMode.LATEST, pipeline: str = "fast",
                     controller: "ControllerConfig | None" = None) -> Firmware:
    """The twin as shipped: the marker detector on the ``fast`` or ``reference`` PL pipeline and
    the landing controller with its default configuration (or ``controller``).

    The PL's numba loops are compiled (or loaded from numba's cache) here, not on the first
    frame: a cold compile takes about 3 s, longer than a PC waits for the DUT's first answer.
    """
    from zynq.controller import ControllerConfig, LandingController
    from zynq.pl.fast import FastPipeline, compile_kernels
    from zynq.pl.reference import ReferencePipeline
    from zynq.ps import MarkerDetector

    pipelines = {"fast": FastPipeline, "reference": ReferencePipeline}
    if pipeline not in pipelines:
        raise ValueError(f"pipeline must be one of {sorted(pipelines)}, got {pipeline!r}")
    compile_kernels()
    detector = MarkerDetector(pipelines[pipeline]())
    return Firmware(detector, LandingController(controller or ControllerConfig()), mode)
