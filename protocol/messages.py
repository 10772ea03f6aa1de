"""The messages of the compact serial protocol, one frozen value type each.

PC -> DUT (4-byte frames): :class:`AltitudeMetres`, :class:`AltitudeCentimetres`,
:class:`RingSize`, :class:`SquareSize`, :class:`Trigger`.
DUT -> PC (``c:data`` lines): :class:`VelocitySetpoint`, :class:`YawRateSetpoint`, :class:`Land`,
:class:`NeedAltitude`, :class:`NeedFigures`, :class:`TriggerAck`.

Every constructor validates its fields and raises :class:`ValueError` naming the field and its
range, so a message that exists is always one the wire format can carry. Integer fields accept any
integral number (not ``bool``) and store a plain ``int``; float fields accept any finite real
number within the range of the wire format and store a ``float``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TypeAlias

# DUT -> PC numbers are written with 3 decimals; this bound keeps every line far below the
# decoder's 64-byte limit ("v:-999.999,-999.999,-999.999" is 28 bytes).
MAX_ABS_SETPOINT = 999.999


def _check_int(owner: object, field: str, value: object, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not 0 <= value <= high:
        raise ValueError(
            f"{type(owner).__name__}.{field} must be an integer in 0..{high}, got {value!r}"
        )
    return int(value)


def _check_real(owner: object, field: str, value: object) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not math.isfinite(value)
        or abs(value) > MAX_ABS_SETPOINT
    ):
        raise ValueError(
            f"{type(owner).__name__}.{field} must be a finite number in "
            f"-{MAX_ABS_SETPOINT}..{MAX_ABS_SETPOINT}, got {value!r}"
        )
    return float(value)


def _check_bool(owner: object, field: str, value: object) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{type(owner).__name__}.{field} must be True or False, got {value!r}")
    return value


# --- PC -> DUT -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AltitudeMetres:
    """Whole metres of the altitude above ground (frame ``Am dd``), 0..99."""

    value: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _check_int(self, "value", self.value, 99))


@dataclass(frozen=True, slots=True)
class AltitudeCentimetres:
    """Centimetres part of the altitude above ground (frame ``Ac dd``), 0..99."""

    value: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _check_int(self, "value", self.value, 99))


@dataclass(frozen=True, slots=True)
class RingSize:
    """Expected ring (circle) size in pixels at the current altitude (frame ``C ddd``), 0..999."""

    value_px: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "value_px", _check_int(self, "value_px", self.value_px, 999))


@dataclass(frozen=True, slots=True)
class SquareSize:
    """Expected square size in pixels at the current altitude (frame ``S ddd``), 0..999."""

    value_px: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "value_px", _check_int(self, "value_px", self.value_px, 999))


@dataclass(frozen=True, slots=True)
class Trigger:
    """Start (``T111``, ``on=True``) or stop (``T000``) the landing algorithm."""

    on: bool

    def __post_init__(self) -> None:
        _check_bool(self, "on", self.on)


# --- DUT -> PC -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class VelocitySetpoint:
    """Velocity setpoint in the body frame FRD (forward, right, down), m/s (``v:vx,vy,vz``)."""

    vx_m_s: float
    vy_m_s: float
    vz_m_s: float

    def __post_init__(self) -> None:
        for field in ("vx_m_s", "vy_m_s", "vz_m_s"):
            object.__setattr__(self, field, _check_real(self, field, getattr(self, field)))


@dataclass(frozen=True, slots=True)
class YawRateSetpoint:
    """Yaw-rate setpoint in degrees per second, positive clockwise seen from above (``y:rate``)."""

    yaw_rate_deg_s: float

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "yaw_rate_deg_s", _check_real(self, "yaw_rate_deg_s", self.yaw_rate_deg_s)
        )


@dataclass(frozen=True, slots=True)
class Land:
    """Land now: the descent reached H_L, hand over to the autopilot's land mode (``l:``)."""


@dataclass(frozen=True, slots=True)
class NeedAltitude:
    """The DUT asks for the altitude; the PC answers ``Am..Ac..`` (``a:``)."""


@dataclass(frozen=True, slots=True)
class NeedFigures:
    """The DUT asks for the expected figure sizes; the PC answers ``C...S...`` (``f:``)."""


@dataclass(frozen=True, slots=True)
class TriggerAck:
    """The DUT acknowledges ``T111`` (``t:1``, ``on=True``) or ``T000`` (``t:0``)."""

    on: bool

    def __post_init__(self) -> None:
        _check_bool(self, "on", self.on)


PcMessage: TypeAlias = AltitudeMetres | AltitudeCentimetres | RingSize | SquareSize | Trigger
DutMessage: TypeAlias = (
    VelocitySetpoint | YawRateSetpoint | Land | NeedAltitude | NeedFigures | TriggerAck
)
