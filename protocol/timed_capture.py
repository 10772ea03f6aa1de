"""A two-way capture of the serial line with times: what a recording keeps as ``serial.cap``.

Format (docs/recording.md): the 8 bytes ``HILCAP1\\n``, then records of

    time_s (float64, big-endian) | sender (1 byte: ``P`` = pc, ``D`` = dut) | length (uint16) | bytes

one per chunk as it crossed the line (a chunk may hold part of a message, or several): the
decoders of :mod:`protocol.decoding` put each direction back together. ``time_s`` is the
recording's clock (simulated seconds in lockstep). A file cut short by a crash loses at most its
last record.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from typing import BinaryIO

from protocol.capture import DIRECTIONS, Direction, message_record
from protocol.decoding import DutLineDecoder, PcFrameDecoder

MAGIC = b"HILCAP1\n"
_HEADER = struct.Struct(">dcH")
_SENDERS: dict[Direction, bytes] = {"pc": b"P", "dut": b"D"}
_DIRECTION_OF = {code: direction for direction, code in _SENDERS.items()}
MAX_CHUNK_BYTES = 0xFFFF


class CaptureFormatError(ValueError):
    """Not a timed capture, or one whose record is damaged (the message says where)."""


@dataclass(frozen=True, slots=True)
class CapturedChunk:
    t_s: float
    sender: Direction
    data: bytes


class TimedCaptureWriter:
    """Appends chunks to ``stream`` (opened binary for writing), flushed as they come."""

    def __init__(self, stream: BinaryIO) -> None:
        self._stream = stream
        stream.write(MAGIC)
        stream.flush()

    def write(self, t_s: float, sender: Direction, data: bytes) -> None:
        for start in range(0, len(data), MAX_CHUNK_BYTES):
            part = data[start:start + MAX_CHUNK_BYTES]
            self._stream.write(_HEADER.pack(t_s, _SENDERS[sender], len(part)) + part)
        self._stream.flush()

    def close(self) -> None:
        self._stream.close()


def is_timed_capture(head: bytes) -> bool:
    """Whether a file starting with ``head`` is a timed capture."""
    return head.startswith(MAGIC)


def read_timed_capture(stream: BinaryIO) -> Iterator[CapturedChunk]:
    """The chunks of a timed capture, in order. A record cut off by the end of the file (the
    recorder was killed mid-write) ends the iteration quietly; a bad sender byte raises
    :class:`CaptureFormatError`."""
    if stream.read(len(MAGIC)) != MAGIC:
        raise CaptureFormatError("not a timed capture (no HILCAP1 header)")
    offset = len(MAGIC)
    while len(header := stream.read(_HEADER.size)) == _HEADER.size:
        t_s, code, length = _HEADER.unpack(header)
        if code not in _DIRECTION_OF:
            raise CaptureFormatError(f"bad sender byte {code!r} in the record at byte {offset}")
        data = stream.read(length)
        if len(data) < length:
            return
        yield CapturedChunk(t_s, _DIRECTION_OF[code], data)
        offset += _HEADER.size + length


def decode_timed_capture(stream: BinaryIO, direction: Direction | None = None
                         ) -> Iterator[dict[str, object]]:
    """The messages of a timed capture as records (``protocol.capture``'s shapes) with ``t_s``
    (when the chunk that completed it crossed) and ``from``; only ``direction``'s when given.
    Then one summary record per direction, with ``from``."""
    directions = DIRECTIONS if direction is None else (direction,)
    decoders = {"pc": PcFrameDecoder(), "dut": DutLineDecoder()}
    for chunk in read_timed_capture(stream):
        if chunk.sender not in directions:
            continue
        for message in decoders[chunk.sender].feed(chunk.data):
            yield {"t_s": round(chunk.t_s, 6), "from": chunk.sender, **message_record(message)}
    for name in directions:
        decoder = decoders[name]
        decoder.finish()
        yield {"type": "summary", "from": name, "messages": decoder.messages,
               "skipped_bytes": decoder.skipped_bytes, "malformed": decoder.malformed}
