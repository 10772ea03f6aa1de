"""Message value types: validation names the field and its range; values are normalised."""

import dataclasses
import math

import pytest

from protocol.messages import (
    AltitudeCentimetres,
    AltitudeMetres,
    Land,
    RingSize,
    SquareSize,
    Trigger,
    TriggerAck,
    VelocitySetpoint,
    YawRateSetpoint,
)


@pytest.mark.parametrize(
    ("make", "good", "bad", "words"),
    [
        (AltitudeMetres, 99, 100, ("AltitudeMetres.value", "0..99")),
        (AltitudeCentimetres, 0, -1, ("AltitudeCentimetres.value", "0..99")),
        (RingSize, 999, 1000, ("RingSize.value_px", "0..999")),
        (SquareSize, 26, 9.5, ("SquareSize.value_px", "0..999")),
        (AltitudeMetres, 9, True, ("AltitudeMetres.value",)),
    ],
)
def test_integer_fields_refuse_out_of_range(make, good, bad, words) -> None:
    assert make(good) == make(good)
    with pytest.raises(ValueError) as error:
        make(bad)
    for word in words:
        assert word in str(error.value)


def test_integral_numbers_are_stored_as_int() -> None:
    class Seven(int):
        pass

    size = RingSize(Seven(7))
    assert type(size.value_px) is int and size == RingSize(7)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1000.0, -999.9991, "1.0", True])
def test_setpoints_refuse_non_finite_or_out_of_range(bad) -> None:
    with pytest.raises(ValueError, match=r"VelocitySetpoint\.vy_m_s .*-999\.999\.\.999\.999"):
        VelocitySetpoint(0.0, bad, 0.0)
    with pytest.raises(ValueError, match=r"YawRateSetpoint\.yaw_rate_deg_s"):
        YawRateSetpoint(bad)


def test_setpoints_store_floats() -> None:
    setpoint = VelocitySetpoint(1, -2, 999.999)
    assert all(type(v) is float for v in (setpoint.vx_m_s, setpoint.vy_m_s, setpoint.vz_m_s))


@pytest.mark.parametrize("make", [Trigger, TriggerAck])
def test_flags_must_be_bool(make) -> None:
    assert make(True).on is True
    with pytest.raises(ValueError, match=r"\.on must be True or False"):
        make(1)


def test_messages_are_frozen_and_slotted() -> None:
    altitude = AltitudeMetres(9)
    with pytest.raises(dataclasses.FrozenInstanceError):
        altitude.value = 10  # type: ignore[misc]
    assert not hasattr(altitude, "__dict__")
    assert Land() == Land() and hash(Land()) == hash(Land())
