"""Errors of the built-in vehicle."""

from __future__ import annotations

from protocol.errors import HilLandingError


class VehicleError(HilLandingError):
    """Base class of the built-in vehicle's deliberate errors."""


class VehicleConfigError(VehicleError, ValueError):
    """A bad constructor argument: unknown personality, malformed MAVLink URL."""


class VehicleStateError(VehicleError, RuntimeError):
    """An operation the vehicle's state does not allow (e.g. advancing before ``open()``)."""
