"""Decode a captured byte stream of one direction into JSON-ready records.

The record shapes are an interface (``hil-landing decode`` prints them, later tooling reads them):

- from pc: ``{"type": "altitude_m", "value": 9}``, ``{"type": "altitude_cm", "value": 87}``,
  ``{"type": "ring_size", "value": 128}``, ``{"type": "square_size", "value": 26}``,
  ``{"type": "trigger", "on": true}``
- from dut: ``{"type": "velocity", "vx": 3.456, "vy": 7.892, "vz": 1.936}``,
  ``{"type": "yaw_rate", "value": -12.5}``, ``{"type": "land"}``, ``{"type": "need_altitude"}``,
  ``{"type": "need_figures"}``, ``{"type": "trigger_ack", "on": true}``
- last: ``{"type": "summary", "messages": N, "skipped_bytes": N, "malformed": N}``
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import BinaryIO, Literal

from protocol.decoding import DutLineDecoder, PcFrameDecoder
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

Direction = Literal["pc", "dut"]
DIRECTIONS: tuple[Direction, ...] = ("pc", "dut")
CHUNK_BYTES = 1 << 16


def message_record(message: PcMessage | DutMessage) -> dict[str, object]:
    """The JSON-ready record of one message (shapes in the module docstring)."""
    match message:
        case AltitudeMetres(value=value):
            return {"type": "altitude_m", "value": value}
        case AltitudeCentimetres(value=value):
            return {"type": "altitude_cm", "value": value}
        case RingSize(value_px=value):
            return {"type": "ring_size", "value": value}
        case SquareSize(value_px=value):
            return {"type": "square_size", "value": value}
        case Trigger(on=on):
            return {"type": "trigger", "on": on}
        case VelocitySetpoint(vx_m_s=vx, vy_m_s=vy, vz_m_s=vz):
            return {"type": "velocity", "vx": vx, "vy": vy, "vz": vz}
        case YawRateSetpoint(yaw_rate_deg_s=rate):
            return {"type": "yaw_rate", "value": rate}
        case Land():
            return {"type": "land"}
        case NeedAltitude():
            return {"type": "need_altitude"}
        case NeedFigures():
            return {"type": "need_figures"}
        case TriggerAck(on=on):
            return {"type": "trigger_ack", "on": on}
    raise TypeError(f"not a protocol message: {message!r}")


def decode_capture(
    stream: BinaryIO, direction: Direction, chunk_bytes: int = CHUNK_BYTES
) -> Iterator[dict[str, object]]:
    """Records of the messages sent by ``direction`` in ``stream``, then the summary record.

    Reads as the bytes come (a pipe from a live port works), so records appear as soon as their
    message is complete. A frame or line cut off by the end of the stream counts as malformed.
    """
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {', '.join(DIRECTIONS)}, got {direction!r}")
    decoder = PcFrameDecoder() if direction == "pc" else DutLineDecoder()
    read = getattr(stream, "read1", stream.read)  # read1: whatever has arrived, up to the size
    while chunk := read(chunk_bytes):
        for message in decoder.feed(chunk):
            yield message_record(message)
    decoder.finish()
    yield {
        "type": "summary",
        "messages": decoder.messages,
        "skipped_bytes": decoder.skipped_bytes,
        "malformed": decoder.malformed,
    }
