"""`hil-landing dut`: the software twin running as a standalone DUT on a serial port.

The process loop moves bytes between the serial port and :class:`zynq.firmware.Firmware` and
frames from a video source into it; all protocol logic lives in the firmware.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import select
import signal
from collections.abc import Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the CLI imports this module for --help: keep numpy and the twin out of it
    from protocol.serial_link import SerialLink
    from zynq.firmware import Firmware
    from zynq.video import FrameSource

logger = logging.getLogger(__name__)

# Wait this long per turn for a source that cannot be waited on (an OpenCV capture thread).
POLL_S = 0.005
# Lockstep frames the twin accepts ahead of the one in progress before it pushes back.
LOCKSTEP_BACKLOG = 8


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add this package's subcommands (each sets ``handler`` to a function of the namespace)."""
    parser = subparsers.add_parser(
        "dut",
        help="run the software twin as a standalone DUT on a serial port",
        description="Run the DUT's software twin: it speaks the compact protocol on --serial "
        "(answers T111/T000, asks a:/f: for each frame, sends v:/y:/l:) and takes frames from "
        "--video. Stop with Ctrl-C.",
    )
    parser.add_argument("--serial", required=True, metavar="URL",
                        help="serial port: a device (/dev/ttyUSB0), a pty path, or a pyserial "
                        "URL (socket://127.0.0.1:PORT)")
    parser.add_argument("--baud", type=int, default=57600, help="baud rate (default 57600)")
    parser.add_argument("--video", metavar="SOURCE",
                        help="frames: unix:///path/to.sock (the companion's video link), a "
                        "camera index or /dev/videoN, or a video file (OpenCV, real time). "
                        "Without it the twin answers the protocol but sees no frames.")
    parser.add_argument("--lockstep", action="store_true",
                        help="process every frame exactly once, in order (default: real time, "
                        "the latest frame wins)")
    parser.add_argument("--pipeline", choices=("fast", "reference"), default="fast",
                        help="PL implementation (default fast)")
    parser.set_defaults(handler=_run_dut)


def _run_dut(args: argparse.Namespace) -> int:
    from protocol.serial_link import SerialLink, open_serial
    from zynq.firmware import default_firmware
    from zynq.video import FrameMode, open_frame_source

    mode = FrameMode.EVERY if args.lockstep else FrameMode.LATEST
    firmware = default_firmware(mode, args.pipeline)
    try:
        with _sigterm_as_stop(), contextlib.ExitStack() as stack:
            port = open_serial(args.serial, args.baud, timeout=0)
            link = stack.enter_context(SerialLink(port))
            source = None
            if args.video is not None:
                source = stack.enter_context(
                    contextlib.closing(open_frame_source(args.video, mode)))
            logger.info("dut: serving %s, video %s, %s", args.serial, args.video or "none",
                        mode.value)
            serve(link, _fileno(port), source, firmware)
    except StopRequested:
        logger.info("dut: stopped")
    return 0


def serve(link: SerialLink, link_fd: int | None, source: FrameSource | None,
          firmware: Firmware) -> None:
    """Run the firmware on ``link`` until interrupted (KeyboardInterrupt) or the link fails.

    ``link_fd``, when known, lets the loop sleep in ``select`` until a byte or a frame comes;
    without it the loop waits on the link's read timeout instead.
    In lockstep frames are taken from the source while fewer than ``LOCKSTEP_BACKLOG`` wait in
    the firmware, so a PC may send a few frames ahead of its answers; beyond that the transport
    pushes back on the sender. In real time every frame is taken at once and the firmware keeps
    the newest.
    """
    from zynq.video import FrameMode
    while True:
        wants_frame = source is not None and (
            firmware.mode is FrameMode.LATEST or firmware.waiting_frames < LOCKSTEP_BACKLOG)
        busy = False
        data = link.read_available() if link_fd is not None else link.read(POLL_S)
        if data:
            _send(link, firmware.on_serial(data))
            busy = True
        if wants_frame:
            frame = source.receive(0.0)
            if frame is not None:
                _send(link, firmware.on_frame(frame))
                busy = True
        if busy or link_fd is None:
            continue
        # Nothing to do: sleep until a byte or a frame may have come.
        video_fd = source.fileno() if wants_frame else None
        fds = [link_fd] + ([video_fd] if video_fd is not None else [])
        select.select(fds, [], [], POLL_S if wants_frame and video_fd is None else None)


def _fileno(port: object) -> int | None:
    """The port's descriptor, or None for pyserial URL handlers that have none (loop://)."""
    try:
        return port.fileno()
    except (AttributeError, OSError, ValueError):
        return None


def _send(link: SerialLink, data: bytes) -> None:
    if data:
        link.write(data)


class StopRequested(KeyboardInterrupt):
    """A SIGTERM: whoever started the twin (the companion's ``--dut twin-pty``) is done with it.
    It unwinds like Ctrl-C, closing port and socket, but ends quietly with exit status 0."""


@contextlib.contextmanager
def _sigterm_as_stop() -> Iterator[None]:
    def stop(signum: int, frame: object) -> None:
        raise StopRequested

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
