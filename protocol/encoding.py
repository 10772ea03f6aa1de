"""Encoders: message -> the exact bytes on the wire. Pure functions, no I/O.

PC -> DUT frames are 4 ASCII bytes without terminator: ``Am09``, ``Ac87``, ``C128``, ``S026``,
``T111`` / ``T000``. DUT -> PC messages are lines ``c:data\\n``; numbers are written in fixed
point with exactly 3 decimals (``v:3.456,7.892,1.936\\n``, ``y:-12.500\\n``), rounded to nearest,
and a value that rounds to zero is written ``0.000`` (never ``-0.000``).
"""

from __future__ import annotations

import math
import numbers
from decimal import ROUND_HALF_UP, Decimal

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

MAX_ALTITUDE_M = 99.99


def _fixed3(value: float) -> str:
    # round() first so that values rounding to zero lose their sign (-0.0 + 0.0 == +0.0).
    return f"{round(value, 3) + 0.0:.3f}"


def encode(message: PcMessage | DutMessage) -> bytes:
    """The wire bytes of any message of either direction."""
    match message:
        case AltitudeMetres(value=value):
            return b"Am%02d" % value
        case AltitudeCentimetres(value=value):
            return b"Ac%02d" % value
        case RingSize(value_px=value):
            return b"C%03d" % value
        case SquareSize(value_px=value):
            return b"S%03d" % value
        case Trigger(on=on):
            return b"T111" if on else b"T000"
        case VelocitySetpoint(vx_m_s=vx, vy_m_s=vy, vz_m_s=vz):
            return f"v:{_fixed3(vx)},{_fixed3(vy)},{_fixed3(vz)}\n".encode("ascii")
        case YawRateSetpoint(yaw_rate_deg_s=rate):
            return f"y:{_fixed3(rate)}\n".encode("ascii")
        case Land():
            return b"l:\n"
        case NeedAltitude():
            return b"a:\n"
        case NeedFigures():
            return b"f:\n"
        case TriggerAck(on=on):
            return b"t:1\n" if on else b"t:0\n"
    raise TypeError(f"not a protocol message: {message!r}")


def split_altitude(altitude_m: float) -> tuple[AltitudeMetres, AltitudeCentimetres]:
    """Altitude in metres -> (whole metres, centimetres), rounded to the nearest centimetre.

    Rounding carries into the metres (9.996 -> 10 m 0 cm); halves round up. Out of 0..99.99 m
    (or not a finite number) -> ValueError.
    """
    if (
        isinstance(altitude_m, bool)
        or not isinstance(altitude_m, numbers.Real)
        or not (math.isfinite(altitude_m) and 0.0 <= altitude_m <= MAX_ALTITUDE_M)
    ):
        raise ValueError(f"altitude_m must be in 0..{MAX_ALTITUDE_M} m, got {altitude_m!r}")
    # Decimal(float) is exact: rounding sees the true binary value (no 1.005 * 100 surprise).
    exact_cm = Decimal(float(altitude_m)).scaleb(2)
    centimetres = int(exact_cm.quantize(Decimal(1), rounding=ROUND_HALF_UP))
    metres, rest = divmod(centimetres, 100)
    return AltitudeMetres(metres), AltitudeCentimetres(rest)


def encode_altitude(altitude_m: float) -> bytes:
    """Both altitude frames, ``AmddAcdd``: 9.87 -> ``b"Am09Ac87"``, 9.996 -> ``b"Am10Ac00"``."""
    metres, centimetres = split_altitude(altitude_m)
    return encode(metres) + encode(centimetres)


def encode_figures(ring_px: int, square_px: int) -> bytes:
    """Both expected-size frames, ``CdddSddd``: (128, 26) -> ``b"C128S026"``."""
    return encode(RingSize(ring_px)) + encode(SquareSize(square_px))
