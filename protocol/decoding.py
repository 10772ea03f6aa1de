"""Incremental decoders, one per direction: fed arbitrary chunks of bytes, they return messages.

Both are plain objects that never touch a port. ``feed`` never raises on any bytes, and gives the
same messages and the same counters for any split of the same stream. Counters (public ints):

- ``messages``: messages decoded,
- ``skipped_bytes``: bytes that were not part of a decoded message (noise, broken frames),
- ``malformed``: frames or lines that started like a message but were not a valid one.

Bytes still waiting for the rest of a frame or line are counted only once that is decided;
:meth:`finish` settles them at the end of a stream.
"""

from __future__ import annotations

import logging
import re

from protocol.messages import (
    AltitudeCentimetres,
    AltitudeMetres,
    DutMessage,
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

_log = logging.getLogger(__name__)

FRAME_LETTERS = b"ACST"
FRAME_BYTES = 4
MAX_LINE_BYTES = 64

_FRAME_LETTER = re.compile(rb"[ACST]")
_FRAME = re.compile(rb"A[mc]\d\d|[CS]\d\d\d|T(?:111|000)")
_DIGITS = b"0123456789"


def _fits(frame: bytes, byte: int) -> bool:
    """Whether ``byte`` may follow ``frame`` (a frame letter and 0-2 bytes that fit)."""
    letter, position = frame[0], len(frame)
    if letter == ord("A"):
        return byte in b"mc" if position == 1 else byte in _DIGITS
    if letter == ord("T"):
        return byte in b"01" if position == 1 else byte == frame[1]
    return byte in _DIGITS


def _frame_message(frame: bytes) -> PcMessage:
    """The message of a 4-byte frame that matched ``_FRAME``."""
    letter, kind = frame[0], frame[1]
    if letter == ord("A"):
        value = int(frame[2:])
        return AltitudeMetres(value) if kind == ord("m") else AltitudeCentimetres(value)
    if letter == ord("C"):
        return RingSize(int(frame[1:]))
    if letter == ord("S"):
        return SquareSize(int(frame[1:]))
    return Trigger(kind == ord("1"))


class PcFrameDecoder:
    """Decodes the PC -> DUT frames (``Am``/``Ac`` dd, ``C``/``S`` ddd, ``T111``/``T000``).

    A scanner like the board's ring-buffer decoder: it looks for a frame letter (``A``, ``C``,
    ``S``, ``T``; any other byte is noise and skipped) and checks the bytes that follow.

    A frame cut short by the next frame letter (``Am0C128``) is malformed: the letter and the
    bytes after it up to the new letter are skipped, and decoding restarts AT the new letter, so
    ``C128`` is decoded. Since frame bodies never contain a frame letter, a valid frame is
    recovered whatever noise precedes it. Any other byte that does not fit (``C1x8``, ``T101``,
    ``Ax09``) also makes the frame malformed, and its bytes are skipped as noise.
    """

    def __init__(self) -> None:
        self.messages = 0
        self.skipped_bytes = 0
        self.malformed = 0
        self._pending = b""  # a frame letter and the bytes after it that fit so far

    def feed(self, data: bytes) -> list[PcMessage]:
        """Decode the next chunk of the stream; returns the frames it completed."""
        buffer = self._pending + bytes(data)
        self._pending = b""
        found: list[PcMessage] = []
        index, size = 0, len(buffer)
        while index < size:
            letter = _FRAME_LETTER.search(buffer, index)
            if letter is None:
                self.skipped_bytes += size - index
                break
            start = letter.start()
            self.skipped_bytes += start - index
            if _FRAME.match(buffer, start):
                found.append(_frame_message(buffer[start : start + FRAME_BYTES]))
                index = start + FRAME_BYTES
                continue
            end = min(start + FRAME_BYTES, size)
            position = start + 1
            while position < end and _fits(buffer[start:position], buffer[position]):
                position += 1
            if position == size:  # every byte so far fits: the rest is still to come
                self._pending = buffer[start:]
                break
            # Skip only the letter: the fitting bytes after it are not letters and are skipped
            # as noise by the next search, which stops at the letter that cut the frame short.
            _log.debug("malformed frame %r", buffer[start : position + 1])
            self.malformed += 1
            self.skipped_bytes += 1
            index = start + 1
        self.messages += len(found)
        return found

    def finish(self) -> None:
        """End of stream: a frame still waiting for its last bytes is malformed."""
        if self._pending:
            self.malformed += 1
            self.skipped_bytes += len(self._pending)
            self._pending = b""


_LINE_START = re.compile(rb"[vylaft]:")
_NUMBER = re.compile(rb"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")


def _number(text: bytes) -> float | None:
    return float(text) if _NUMBER.fullmatch(text) else None


def _line_message(letter: int, payload: bytes) -> DutMessage | None:
    """The message of one line, or None when its payload is not valid for its letter."""
    try:
        if letter == ord("v"):
            parts = [_number(part) for part in payload.split(b",")]
            if len(parts) == 3 and None not in parts:
                return VelocitySetpoint(*parts)
        elif letter == ord("y"):
            rate = _number(payload)
            if rate is not None:
                return YawRateSetpoint(rate)
        elif letter == ord("t"):
            if payload in (b"0", b"1"):
                return TriggerAck(payload == b"1")
        elif not payload:
            return {ord("l"): Land, ord("a"): NeedAltitude, ord("f"): NeedFigures}[letter]()
    except ValueError:  # a number out of the message's range, infinite (1e999) included
        pass
    return None


class DutLineDecoder:
    """Decodes the DUT -> PC lines ``c:data\\n`` (``v``, ``y``, ``l``, ``a``, ``f``, ``t``).

    A line ends at ``\\n`` (a ``\\r`` before it is tolerated) and holds at most 64 bytes before
    its newline. The message starts at the LAST ``c:`` of a known letter in the line; the bytes
    before it are noise (garbage at power-up, the tail of a broken line), so one message is
    recovered per line. Numbers are decimals with optional sign, fraction and exponent
    (``3.456``, ``-12.5``, ``1e-3``); ``nan``/``inf``, a value beyond +-999.999, a wrong number
    of values or a payload where none belongs (``l:x``) make the line malformed. A line without
    any ``c:`` start is noise (skipped, not malformed). A line that passes 64 bytes without a
    newline is malformed and dropped up to its newline.
    """

    def __init__(self) -> None:
        self.messages = 0
        self.skipped_bytes = 0
        self.malformed = 0
        self._line = bytearray()  # the current line so far, without its newline
        self._overlong = False  # the current line passed the limit: drop it up to its newline

    def feed(self, data: bytes) -> list[DutMessage]:
        """Decode the next chunk of the stream; returns the messages of the lines it ended."""
        data = bytes(data)
        found: list[DutMessage] = []
        position, size = 0, len(data)
        while position < size:
            newline = data.find(b"\n", position)
            end = size if newline < 0 else newline
            if self._overlong:
                self.skipped_bytes += end - position
            else:
                self._line += data[position:end]
                if len(self._line) > MAX_LINE_BYTES:
                    _log.debug("line longer than %d bytes: %r...", MAX_LINE_BYTES, self._line[:16])
                    self.malformed += 1
                    self.skipped_bytes += len(self._line)
                    self._line.clear()
                    self._overlong = True
            if newline < 0:
                break
            if self._overlong:
                self.skipped_bytes += 1
                self._overlong = False
            else:
                message = self._end_line(bytes(self._line))
                if message is not None:
                    found.append(message)
                self._line.clear()
            position = newline + 1
        self.messages += len(found)
        return found

    def _end_line(self, line: bytes) -> DutMessage | None:
        body = line[:-1] if line.endswith(b"\r") else line
        starts = list(_LINE_START.finditer(body))
        if not starts:
            self.skipped_bytes += len(line) + 1
            return None
        begin, payload = starts[-1].span()
        self.skipped_bytes += begin
        message = _line_message(body[begin], body[payload:])
        if message is None:
            _log.debug("malformed line %r", line)
            self.malformed += 1
            self.skipped_bytes += len(line) + 1 - begin
        return message

    def finish(self) -> None:
        """End of stream: a line without its newline is dropped, malformed if it began a message."""
        if self._line:
            self.skipped_bytes += len(self._line)
            if _LINE_START.search(self._line):
                self.malformed += 1
        self._line.clear()
        self._overlong = False
