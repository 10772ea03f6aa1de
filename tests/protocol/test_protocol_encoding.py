"""Encoders produce the exact bytes of the paper, DESIGN.md and the reference client."""

import math

import pytest

from protocol.encoding import encode, encode_altitude, encode_figures, split_altitude
from protocol.messages import (
    AltitudeCentimetres,
    AltitudeMetres,
    Land,
    NeedAltitude,
    NeedFigures,
    RingSize,
    SquareSize,
    Trigger,
    TriggerAck,
    VelocitySetpoint,
    YawRateSetpoint,
)


@pytest.mark.parametrize(
    ("message", "wire"),
    [
        (AltitudeMetres(9), b"Am09"),
        (AltitudeCentimetres(87), b"Ac87"),
        (RingSize(128), b"C128"),
        (SquareSize(26), b"S026"),
        (SquareSize(0), b"S000"),
        (Trigger(True), b"T111"),
        (Trigger(False), b"T000"),
        (VelocitySetpoint(3.456, 7.892, 1.936), b"v:3.456,7.892,1.936\n"),  # the paper's example
        (VelocitySetpoint(-0.0004, 0.0005, -999.999), b"v:0.000,0.001,-999.999\n"),
        (YawRateSetpoint(-12.5), b"y:-12.500\n"),
        (Land(), b"l:\n"),
        (NeedAltitude(), b"a:\n"),
        (NeedFigures(), b"f:\n"),
        (TriggerAck(True), b"t:1\n"),
        (TriggerAck(False), b"t:0\n"),
    ],
)
def test_exact_bytes(message, wire) -> None:
    assert encode(message) == wire


@pytest.mark.parametrize(
    ("altitude_m", "wire"),
    [
        (9.87, b"Am09Ac87"),  # the paper's example (its "Ac89" is a typo)
        (9.996, b"Am10Ac00"),  # rounding carries into the metres
        (9.994, b"Am09Ac99"),
        (0.0, b"Am00Ac00"),
        (0.125, b"Am00Ac13"),  # an exact half rounds up
        (1.005, b"Am01Ac00"),  # 1.005 is 1.00499999... in binary: rounds down, no x*100 error
        (99.99, b"Am99Ac99"),
        (5, b"Am05Ac00"),
    ],
)
def test_altitude_frames(altitude_m, wire) -> None:
    assert encode_altitude(altitude_m) == wire


@pytest.mark.parametrize("bad", [-0.01, 99.995, 100.0, math.nan, math.inf, "9.87", True])
def test_altitude_out_of_range_names_field_and_range(bad) -> None:
    with pytest.raises(ValueError, match=r"altitude_m must be in 0\.\.99\.99 m"):
        encode_altitude(bad)


def test_split_altitude_gives_messages() -> None:
    assert split_altitude(12.34) == (AltitudeMetres(12), AltitudeCentimetres(34))


def test_figures_frames() -> None:
    assert encode_figures(128, 26) == b"C128S026"
    assert encode_figures(7, 999) == b"C007S999"
    with pytest.raises(ValueError, match=r"RingSize\.value_px must be an integer in 0\.\.999"):
        encode_figures(1097, 219)


def test_encode_refuses_non_messages() -> None:
    with pytest.raises(TypeError, match="not a protocol message"):
        encode(b"Am09")  # type: ignore[arg-type]
