"""Errors of the flight-controller client (``companion.fc``).

Each inherits the matching builtin where one fits (``TimeoutError``, ``ConnectionError``) so a
caller can catch either family. Bad arguments, bad URLs included, stay plain ``ValueError``.
"""

from __future__ import annotations

from protocol.errors import HilLandingError


class FlightControllerError(HilLandingError):
    """Root of every deliberate flight-controller error."""


class NotConnectedError(FlightControllerError):
    """A method that needs the autopilot was called before ``connect()`` (or after ``close()``)."""


class FlightControllerConnectionError(FlightControllerError, ConnectionError):
    """The link to the flight controller cannot be opened, or the peer closed it."""


class FlightControllerTimeout(FlightControllerError, TimeoutError):
    """Something the client waited for did not happen before its deadline."""


class CommandTimeout(FlightControllerTimeout):
    """A command got no COMMAND_ACK, even after retries."""

    def __init__(self, command: str, attempts: int, ack_timeout_s: float) -> None:
        self.command = command
        self.attempts = attempts
        super().__init__(
            f"{command}: no COMMAND_ACK after {attempts} attempt(s) of {ack_timeout_s:g} s each "
            "(is the autopilot connected and the link two-way?)"
        )


class CommandRejected(FlightControllerError):
    """The autopilot answered a command with a result other than ACCEPTED.

    ``command`` and ``result`` are MAV_CMD / MAV_RESULT names without their prefixes
    (``"COMPONENT_ARM_DISARM"``, ``"TEMPORARILY_REJECTED"``); ``text`` explains the result.
    """

    def __init__(self, command: str, command_id: int, result: str, result_code: int,
                 text: str) -> None:
        self.command = command
        self.command_id = command_id
        self.result = result
        self.result_code = result_code
        self.text = text
        super().__init__(f"{command} refused by the autopilot: {result} ({text})")


class ModeChangeError(FlightControllerError):
    """A flight-mode change was refused, or HEARTBEAT never showed the new mode.

    ``requested_mode`` is the mode asked for, ``observed_mode`` what the last HEARTBEAT showed
    (None if none arrived), ``result`` the MAV_RESULT name of the DO_SET_MODE ACK (``"ACCEPTED"``
    when the autopilot accepted the command but did not switch, as PX4 does for OFFBOARD without
    a setpoint stream).
    """

    def __init__(self, requested_mode: str, observed_mode: str | None, result: str,
                 detail: str) -> None:
        self.requested_mode = requested_mode
        self.observed_mode = observed_mode
        self.result = result
        super().__init__(
            f"mode change to {requested_mode} failed: DO_SET_MODE {result}, HEARTBEAT shows "
            f"{observed_mode or 'no mode'} ({detail})"
        )
