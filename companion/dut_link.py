"""The PC side of the DUT protocol: trigger, answer ``a:``/``f:``, collect setpoints per frame.

One class, :class:`DutLink`, over a byte link and a frame sink, whatever the DUT is:

- the twin in this process: :class:`InProcessTwin` is both link and sink, a synchronous adapter
  around :class:`zynq.firmware.Firmware` (deterministic, no threads): :func:`open_in_process_twin`;
- the twin in its own process behind a real pty pair and the Unix-socket video transport:
  :class:`TwinProcess` (spawns ``hil-landing dut``);
- a real board: :func:`open_serial_dut` over a serial port, frames going to a display output.

Per frame the DUT asks ``a:`` (answered with the altitude, ``AmddAcdd``) then ``f:`` (answered
with :func:`sitl.marker.expected_sizes_px` of that altitude, ``CdddSddd``) and ends with ``v:`` and
``y:``, or ``l:`` (see :mod:`zynq.firmware`). :meth:`DutLink.exchange` is the lockstep call: one
frame, its answers, its reply, bounded by a wall-clock timeout. :meth:`DutLink.push` is the
real-time call: send the newest frame, answer what was asked, return the replies that arrived.

Bad messages are counted: the line decoder's malformed lines and skipped bytes, plus messages
that make no sense where they came (a ``y:`` without its ``v:``, an ack nobody asked for, a reply
to an older frame after a timeout).
"""

from __future__ import annotations

import collections
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from protocol.decoding import DutLineDecoder
from protocol.encoding import MAX_ALTITUDE_M, encode, encode_altitude, encode_figures
from protocol.errors import HilLandingError
from protocol.messages import (
    DutMessage,
    Land,
    NeedAltitude,
    NeedFigures,
    Trigger,
    TriggerAck,
    VelocitySetpoint,
    YawRateSetpoint,
)
from zynq.video import FrameMode, FrameSink, VideoError, VideoFrame

if TYPE_CHECKING:
    from protocol.serial_link import PtyPair
    from zynq.controller import ControllerConfig
    from zynq.firmware import Firmware
    from zynq.video import UnixFrameSender

logger = logging.getLogger(__name__)

READ_SLICE_S = 0.05  # longest single wait on the link, so deadlines are kept closely


class DutLinkError(HilLandingError):
    """The DUT link failed."""


class DutTimeoutError(DutLinkError, TimeoutError):
    """The DUT did not answer in time; ``waiting_for`` says what was expected, ``waited_s`` how long."""

    def __init__(self, message: str, waiting_for: str, waited_s: float) -> None:
        super().__init__(message)
        self.waiting_for = waiting_for
        self.waited_s = waited_s


class DutReplyLostError(DutLinkError):
    """The DUT answered a frame but the line garbled the reply; ``frame_id`` names the frame."""

    def __init__(self, message: str, frame_id: int) -> None:
        super().__init__(message)
        self.frame_id = frame_id


class ByteLink(Protocol):
    """What :class:`DutLink` needs of a link; :class:`protocol.serial_link.SerialLink` is one."""

    def write(self, data: bytes) -> None: ...

    def read(self, timeout: float) -> bytes:
        """Wait up to ``timeout`` s for at least one byte; all that arrived (b"" if none)."""
        ...

    def close(self) -> None: ...


@dataclass(frozen=True, slots=True)
class DutReply:
    """What the DUT answered to one frame: a velocity + yaw-rate setpoint, or land.

    ``frame_id``: the frame it answers (in real time: the newest frame sent when the DUT asked
    ``a:`` for it, so two replies may name the same frame if no newer one went out between;
    None when the DUT takes its video from elsewhere). ``latency_s``: wall-clock
    time from sending that frame (or, without one, from the ``a:``) to the reply's arrival.
    """

    frame_id: int | None
    land: bool
    vx_m_s: float
    vy_m_s: float
    vz_m_s: float
    yaw_rate_deg_s: float
    latency_s: float


def default_figures(altitude_m: float) -> tuple[int, int]:
    """Expected (ring, square) sizes in pixels for the default pad and camera."""
    from sitl.marker import expected_sizes_px

    return expected_sizes_px(max(altitude_m, 0.01))


class DutLink:
    """The PC's end of the DUT protocol over ``link`` (bytes) and ``video`` (frames).

    ``figures(altitude_m) -> (ring_px, square_px)`` answers ``f:``; ``timeout_s`` bounds each
    :meth:`exchange`; ``retry_s`` is how long :meth:`start`/:meth:`stop` wait for an ack before
    sending the trigger again.
    """

    def __init__(self, link: ByteLink, video: FrameSink, *,
                 figures: Callable[[float], tuple[int, int]] = default_figures,
                 timeout_s: float = 2.0, retry_s: float = 0.2) -> None:
        if timeout_s <= 0 or retry_s <= 0:
            raise ValueError(f"timeout_s and retry_s must be > 0, got {timeout_s}, {retry_s}")
        self._link = link
        self._video = video
        self._figures = figures
        self.timeout_s = timeout_s
        self.retry_s = retry_s
        self._decoder = DutLineDecoder()
        self._next_id = 0
        self._running = False
        # Frames sent and not yet asked for, (id, wall time sent): the DUT's next a: is for the
        # oldest in lockstep (every frame is processed in order), for the newest in real time.
        self._unasked: collections.deque[tuple[int, float]] = collections.deque()
        self._cycle: tuple[int | None, float] | None = None  # the frame of the DUT's current a:
        # The newest frame sent, (id, wall time): in real time an a: can come after a newer frame
        # already took the place of the one it was for in _unasked, and the next a: then finds
        # _unasked empty though it answers a frame of ours.
        self._newest_sent: tuple[int, float] | None = None
        self._velocity: VelocitySetpoint | None = None
        self._lost: int | None = None  # the last frame whose reply the line garbled
        # For spotting a stalled DUT: when it was last heard; since when it has been quiet
        # though it had something to answer (a frame sent, a nudge); the last nudge; the
        # decoder's noise count at its last message; and whether the last exchange timed out.
        self._heard_s = self._quiet_since = self._nudged_s = time.monotonic()
        self._garbled_at_last_message = 0
        self._resync = False
        self._nudged_cycle = False  # the open cycle was opened by a nudge, not by an a:
        self.unexpected = 0
        self.nudges = 0  # answer sets resent unasked (see _nudge)
        self.last_message: DutMessage | None = None
        self.twin: InProcessTwin | None = None  # the in-process twin behind it, if that is it

    @property
    def next_frame_id(self) -> int:
        """The id the next frame sent will carry."""
        return self._next_id

    def figures_for(self, altitude_m: float) -> tuple[int, int]:
        """The (ring, square) sizes in pixels an ``f:`` at ``altitude_m`` is answered with."""
        return self._figures(altitude_m)

    def record_serial(self, sink: Callable[[str, bytes], None]) -> None:
        """Show every chunk of bytes that crosses the line to ``sink(sender, data)``, sender
        "pc" or "dut" (a recording's serial.cap)."""
        self._link = _RecordedLink(self._link, sink)

    def __enter__(self) -> DutLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def bad_messages(self) -> int:
        """Malformed lines + skipped noise bytes + messages out of place, since the link opened."""
        return self._decoder.malformed + self._decoder.skipped_bytes + self.unexpected

    @property
    def running(self) -> bool:
        return self._running

    def start(self, timeout_s: float = 5.0) -> None:
        """Send ``T111`` every ``retry_s`` until ``t:1`` comes; DutTimeoutError after ``timeout_s``.

        It first stops the DUT the same way (``T000`` until ``t:0``): a DUT left running by an
        earlier session may still wait for the answers to a request nobody will make again, and
        ``T111`` alone would not get it out of that cycle.
        """
        started = time.monotonic()
        self._trigger(False, timeout_s)
        self._trigger(True, max(timeout_s - (time.monotonic() - started), self.retry_s))
        self._begin()

    def _begin(self) -> None:
        """Triggered: no cycle of before counts any more (the DUT starts with its next frame)."""
        self._running = True
        self._cycle = self._velocity = self._lost = None
        self._resync = self._nudged_cycle = False
        self._garbled_at_last_message = self._garbled()
        self._unasked.clear()
        self._newest_sent = None

    def retrigger(self, timeout_s: float = 1.0) -> None:
        """``T111`` alone, for a DUT that went silent: one that restarted (idle) starts its
        landing, one that is still running acknowledges and carries on (no ``T000``, which
        would reset its landing); DutTimeoutError if nothing answers."""
        self._trigger(True, timeout_s)
        self._begin()  # a running DUT may lose the reply of the cycle it was in, no more
        self._resync = True  # and gets the answers it may be stuck waiting for

    def stop(self, timeout_s: float = 5.0) -> None:
        """Send ``T000`` every ``retry_s`` until ``t:0`` comes; DutTimeoutError after ``timeout_s``."""
        self._running = False
        self._trigger(False, timeout_s)

    def _trigger(self, on: bool, timeout_s: float) -> None:
        ack = TriggerAck(on)
        started = time.monotonic()
        deadline = started + timeout_s
        sent = 0
        while True:
            self._link.write(encode(Trigger(on)))
            sent += 1
            retry_at = min(deadline, time.monotonic() + self.retry_s)
            while (remaining := retry_at - time.monotonic()) > 0:
                # Replies still in flight from frames already sent are normal here: dropped.
                if ack in self._read(remaining):
                    logger.info("DUT acknowledged %s after %d send(s)", "T111" if on else "T000",
                                sent)
                    return
            if time.monotonic() >= deadline:
                text = "t:1" if on else "t:0"
                raise DutTimeoutError(
                    f"DUT did not answer {'T111' if on else 'T000'} with {text} within "
                    f"{timeout_s:g} s ({sent} tries)", text, time.monotonic() - started)

    def exchange(self, image: np.ndarray, t_s: float, altitude_m: float,
                 timeout_s: float | None = None) -> DutReply:
        """Lockstep: send one frame, answer its ``a:``/``f:`` with ``altitude_m``, return its reply.

        The DUT must run in lockstep (every frame processed) and be started. Raises
        :class:`DutTimeoutError` if the reply does not come within ``timeout_s`` (default
        ``self.timeout_s``) of wall time: a dead or stuck DUT never hangs the caller.
        """
        self._check(altitude_m)
        waited = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + waited
        frame_id, video_error = self._send_frame(image, t_s, keep_older=True)
        while (remaining := deadline - time.monotonic()) > 0:
            for reply in self._service(self._read(remaining), altitude_m):
                if reply.frame_id == frame_id:
                    return reply
                self.unexpected += 1
                logger.warning("dropped a late reply to frame %s", reply.frame_id)
            if self._lost == frame_id:
                raise DutReplyLostError(f"the DUT's reply to frame {frame_id} was garbled on "
                                        "the line", frame_id)
        self._resync = True
        last = "nothing" if self.last_message is None else repr(self.last_message)
        why = f"; video: {video_error}" if video_error else ""
        raise DutTimeoutError(
            f"DUT gave no reply to frame {frame_id} within {waited:g} s (last message: {last}"
            f"{why})", "reply", waited)

    def push(self, image: np.ndarray, t_s: float, altitude_m: float) -> list[DutReply]:
        """Real time: send the newest frame, answer pending requests, return replies that arrived."""
        self._check(altitude_m)
        self._send_frame(image, t_s, keep_older=False)
        return self.poll(altitude_m)

    def poll(self, altitude_m: float, timeout_s: float = 0.0) -> list[DutReply]:
        """Real time, between frames: answer what the DUT asked, return the replies that arrived.

        Waits up to ``timeout_s`` for the first bytes, then takes what keeps arriving at once
        (an in-process twin answers each of our answers immediately).
        """
        messages = self._read(timeout_s)
        replies = self._service(messages, altitude_m)
        while messages:
            messages = self._read(0.0)
            replies += self._service(messages, altitude_m)
        return replies

    def _check(self, altitude_m: float) -> None:
        if not self._running:
            raise DutLinkError("DUT link is not started (call start() first)")
        if not math.isfinite(altitude_m):
            raise ValueError(f"altitude_m must be a finite number, got {altitude_m}")

    def _send_frame(self, image: np.ndarray, t_s: float, keep_older: bool
                    ) -> tuple[int, VideoError | None]:
        """Send a frame; a video failure is returned, not raised: like a board whose HDMI input
        is dead, the DUT then stays silent and the caller's wait ends in its timeout."""
        frame = VideoFrame(self._next_id, t_s, image)
        self._next_id += 1
        if not self._owed():
            self._quiet_since = time.monotonic()  # the DUT has a frame to answer from now on
        # else its silence counts from when it last spoke: in real time a frame goes out every
        # cycle, and restarting the count on each kept a lost answer from being resent for
        # timeout_s (2 s, 25-35 watchdog trips a trial on real PX4 under `mild`)
        if not keep_older:
            self._unasked.clear()
        self._newest_sent = (frame.frame_id, time.monotonic())
        self._unasked.append(self._newest_sent)
        try:
            self._video.send(frame)
        except VideoError as exc:
            logger.warning("frame %d not delivered: %s", frame.frame_id, exc)
            return frame.frame_id, exc
        return frame.frame_id, None

    def _read(self, timeout_s: float) -> list[DutMessage]:
        messages = self._decoder.feed(self._link.read(min(max(timeout_s, 0.0), READ_SLICE_S)))
        if messages:
            self.last_message = messages[-1]
            self._heard_s = self._quiet_since = time.monotonic()
        return messages

    def _garbled(self) -> int:
        return self._decoder.malformed + self._decoder.skipped_bytes

    def _owed(self) -> bool:
        """The DUT owes us something: a cycle of ours is open (we answered its a: and wait for
        its f: or setpoints), or a frame we sent has not been asked for."""
        return self._cycle is not None or bool(self._unasked)

    def _service(self, messages: list[DutMessage], altitude_m: float) -> list[DutReply]:
        # The DUT answers each of our answers at once and asks for a frame as it gets it; a y:
        # comes right behind its v:. So silence for retry_s while it owes us something, or
        # after garbled input, means a request or an answer was lost, and the DUT will not go
        # on by itself. A DUT silent for timeout_s gets a nudge too.
        now = time.monotonic()
        suspicious = self._owed() or self._garbled() > self._garbled_at_last_message
        if not messages and self._running and (
                self._resync
                or (suspicious and now - self._quiet_since >= self.retry_s)
                or now - max(self._heard_s, self._nudged_s) >= self.timeout_s):
            self._nudge(altitude_m)
        if messages:
            self._garbled_at_last_message = self._garbled()
        replies = []
        for message in messages:
            reply = self._on_message(message, altitude_m)
            if reply is not None:
                replies.append(reply)
        return replies

    def _on_message(self, message: DutMessage, altitude_m: float) -> DutReply | None:
        if isinstance(message, NeedAltitude):
            self._velocity = None
            if self._nudged_cycle:
                self._nudged_cycle = False  # the a: a nudge gave up on came after all
            else:
                # Having never had a frame of ours the DUT has its own video (camera, file):
                # the reply belongs to no frame of ours and its latency counts from this request.
                self._cycle = (self._unasked.popleft() if self._unasked
                               else self._newest_sent or (None, time.monotonic()))
            self._link.write(encode_altitude(min(max(altitude_m, 0.0), MAX_ALTITUDE_M)))
        elif isinstance(message, NeedFigures):
            self._link.write(encode_figures(*self._figures(altitude_m)))
        elif isinstance(message, VelocitySetpoint) and self._cycle is not None:
            if self._velocity is not None:
                self.unexpected += 1  # a v: whose y: never came
            self._velocity = message
        elif isinstance(message, YawRateSetpoint) and self._velocity is not None:
            velocity, self._velocity = self._velocity, None
            return self._reply(False, velocity.vx_m_s, velocity.vy_m_s, velocity.vz_m_s,
                               message.yaw_rate_deg_s)
        elif isinstance(message, YawRateSetpoint) and self._cycle is not None:
            self._lose_cycle("its v: was garbled")
        elif isinstance(message, Land) and self._cycle is not None:
            self._running = False
            return self._reply(True, 0.0, 0.0, 0.0, 0.0)
        elif message == TriggerAck(True) and self._running:
            pass  # a late ack to one of start()'s retries
        else:
            self.unexpected += 1
            logger.debug("unexpected %r", message)
        return None

    def _nudge(self, altitude_m: float) -> None:
        """The line garbled something and the DUT went quiet, or the last wait timed out, or the
        DUT has been silent too long: a request or an answer was probably lost, and the DUT may
        wait for answers for ever.

        Send the whole answer set, as if it had asked: a DUT waiting for the altitude takes
        ``Am``/``Ac`` and then ``C``/``S``, one waiting for the figures takes ``C``/``S``, and one
        waiting for nothing ignores them all. A ``v:`` seen without its ``y:`` is given up.
        """
        self._resync = False
        # At most one nudge per retry_s of silence (per timeout_s when nothing is suspicious).
        self._quiet_since = self._nudged_s = time.monotonic()
        if self._velocity is not None:
            self._lose_cycle("its y: was garbled")
            return
        if self._cycle is None and self._unasked:
            self._cycle = self._unasked.popleft()  # its a: was lost
            self._nudged_cycle = True
        self.nudges += 1
        logger.info("DUT quiet after garbled input: resending the answers (frame %s)",
                    self._cycle[0] if self._cycle else None)
        self._link.write(encode_altitude(min(max(altitude_m, 0.0), MAX_ALTITUDE_M))
                         + encode_figures(*self._figures(altitude_m)))

    def _lose_cycle(self, why: str) -> None:
        assert self._cycle is not None
        self._lost = self._cycle[0]
        logger.warning("reply to frame %s lost: %s", self._lost, why)
        self._cycle = self._velocity = None
        self._nudged_cycle = False
        self.unexpected += 1

    def _reply(self, land: bool, vx: float, vy: float, vz: float, rate: float) -> DutReply:
        assert self._cycle is not None  # setpoints are only accepted inside a cycle
        frame_id, sent = self._cycle
        self._cycle = None
        self._nudged_cycle = False
        return DutReply(frame_id, land, vx, vy, vz, rate, time.monotonic() - sent)

    def close(self) -> None:
        self._link.close()
        self._video.close()


class _RecordedLink:
    """A byte link that shows what crosses it, both ways, to ``sink``."""

    def __init__(self, link: ByteLink, sink: Callable[[str, bytes], None]) -> None:
        self._link = link
        self._sink = sink

    def write(self, data: bytes) -> None:
        self._sink("pc", data)
        self._link.write(data)

    def read(self, timeout: float) -> bytes:
        data = self._link.read(timeout)
        if data:
            self._sink("dut", data)
        return data

    def close(self) -> None:
        self._link.close()


class InProcessTwin:
    """The twin's firmware behind a byte link and a frame sink, in this process, synchronously.

    Every write and frame runs the firmware at once; its output waits for the next read. A read
    that finds nothing sleeps for its timeout, as a silent serial port would.
    """

    def __init__(self, firmware: Firmware,
                 power_on: Callable[[], Firmware] | None = None) -> None:
        self.firmware = firmware
        self._power_on = power_on
        self._out = bytearray()
        self.restarts = 0

    def restart(self) -> None:
        """Power-cycle the twin: a fresh firmware, idle until triggered, with nothing of the
        landing it was flying (the `dut-reset` fault)."""
        if self._power_on is None:
            raise DutLinkError("this twin was made without a way to restart it")
        self.firmware = self._power_on()
        self._out.clear()
        self.restarts += 1

    def write(self, data: bytes) -> None:
        self._out += self.firmware.on_serial(data)

    def send(self, frame: VideoFrame) -> None:
        self._out += self.firmware.on_frame(frame)

    def read(self, timeout: float) -> bytes:
        if not self._out:
            time.sleep(timeout)
        data, self._out = bytes(self._out), bytearray()
        return data

    def close(self) -> None:
        """Nothing to release."""


def _with_sinks(sink: FrameSink, extra: Sequence[FrameSink]) -> FrameSink:
    from companion.video import VideoFanout

    return VideoFanout([sink, *extra]) if extra else sink


def open_in_process_twin(mode: FrameMode = FrameMode.EVERY, pipeline: str = "fast",
                         video_sinks: Sequence[FrameSink] = (),
                         serial: Callable[[ByteLink], ByteLink] | None = None,
                         controller: "ControllerConfig | None" = None,
                         **link_options: object) -> DutLink:
    """A DutLink to a fresh twin in this process (``mode`` EVERY for lockstep).

    ``video_sinks``: more outputs for the same frames (a :class:`companion.video.VideoRecorder`);
    ``serial``: the line between them, made from the twin's own (a fault injector's);
    ``controller``: the twin's controller settings (default: as shipped).
    """
    from zynq.firmware import default_firmware

    def power_on() -> Firmware:
        return default_firmware(mode, pipeline, controller)

    twin = InProcessTwin(power_on(), power_on)
    line = twin if serial is None else serial(twin)
    link = DutLink(line, _with_sinks(twin, video_sinks), **link_options)
    link.twin = twin  # the rig restarts it for the dut-reset fault
    return link


def open_serial_dut(url: str, video: FrameSink, baudrate: int = 57600,
                    **link_options: object) -> DutLink:
    """A DutLink to a DUT on a serial port (a board, or a twin started by hand), frames to ``video``."""
    from protocol.serial_link import SerialLink

    return DutLink(SerialLink.open(url, baudrate, timeout=0), video, **link_options)


class TwinProcess:
    """The twin in its own process (``hil-landing dut``) behind a real pty pair and a video socket.

    ``with TwinProcess() as twin: twin.link.start(); twin.link.exchange(...)``. ``video_sinks``
    get the same frames as the twin (a recorder); ``link_options`` go to :class:`DutLink`. The child is
    stopped with SIGTERM (it closes its port and socket and exits 0, logging only at INFO), and killed
    if it does not exit; :meth:`kill` kills it at once (for fault tests).
    """

    def __init__(self, lockstep: bool = True, pipeline: str = "fast",
                 startup_timeout_s: float = 20.0, video_sinks: Sequence[FrameSink] = (),
                 **link_options: object) -> None:
        self.lockstep = lockstep
        self.pipeline = pipeline
        self.startup_timeout_s = startup_timeout_s
        self.video_sinks = video_sinks
        self.link_options = link_options
        self.process: subprocess.Popen | None = None
        self._link: DutLink | None = None
        self._pty: PtyPair | None = None
        self._tmp: tempfile.TemporaryDirectory | None = None

    @property
    def link(self) -> DutLink:
        if self._link is None:
            raise DutLinkError("twin process is not open (use it as a context manager)")
        return self._link

    def __enter__(self) -> TwinProcess:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def command(self, serial_path: str, socket_path: str) -> list[str]:
        args = [sys.executable, "-m", "companion.cli", "dut", "--serial", serial_path,
                "--video", f"unix://{socket_path}", "--pipeline", self.pipeline]
        return args + (["--lockstep"] if self.lockstep else [])

    def open(self) -> None:
        from protocol.serial_link import PtyPair, SerialLink
        from zynq.video import UnixFrameSender

        self._tmp = tempfile.TemporaryDirectory(prefix="hil-twin-")
        socket_path = os.path.join(self._tmp.name, "video.sock")
        try:
            self._pty = PtyPair()
            self.process = subprocess.Popen(self.command(self._pty.dut_path, socket_path),
                                            stdin=subprocess.DEVNULL)
            video = UnixFrameSender(socket_path)
            try:
                self._connect(video)
            except BaseException:
                video.close()
                raise
            self._link = DutLink(SerialLink.open(self._pty.pc_path, timeout=0),
                                 _with_sinks(video, self.video_sinks), **self.link_options)
        except BaseException:
            self.close()
            raise
        logger.info("twin process %d on %s", self.process.pid, self._pty.dut_path)

    def _connect(self, video: UnixFrameSender) -> None:
        from zynq.video import VideoError

        deadline = time.monotonic() + self.startup_timeout_s
        while True:
            try:
                video.connect(timeout_s=0.2)
                return
            except VideoError:
                if self.process.poll() is not None:
                    raise DutLinkError(f"twin process exited with code {self.process.returncode}"
                                       " before it was ready") from None
                if time.monotonic() >= deadline:
                    raise DutTimeoutError(f"twin process not ready within "
                                          f"{self.startup_timeout_s:g} s", "video socket",
                                          self.startup_timeout_s) from None

    def inject(self, data: bytes, toward_pc: bool = True) -> None:
        """Put ``data`` on the line as noise would: toward the PC (as if the twin sent it) or
        toward the twin (as if the PC did). For fault tests; bytes written while the other side
        writes may land inside its message."""
        if self._pty is None:
            raise DutLinkError("twin process is not open")
        self._pty.inject("pc" if toward_pc else "dut", data)

    def kill(self) -> None:
        """Kill the twin at once, as a crash would (the link then times out)."""
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait()

    def close(self) -> None:
        if self._link is not None:
            self._link.close()
            self._link = None
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                logger.warning("twin process %d ignored SIGTERM; killing it", self.process.pid)
                self.kill()
        if self._pty is not None:
            self._pty.close()
            self._pty = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
