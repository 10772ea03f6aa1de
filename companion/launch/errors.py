"""Errors of the SITL launchers."""

from __future__ import annotations

from protocol.errors import HilLandingError


class LaunchError(HilLandingError):
    """A SITL could not be started, or died."""


class LaunchTimeout(LaunchError, TimeoutError):
    """The SITL started but its HEARTBEAT did not arrive on the expected link in time."""
