"""MAVSDK's result enums turned into the flight-controller client's errors."""

from __future__ import annotations

from typing import Any

from companion.fc.errors import (CommandRejected, FlightControllerConnectionError,
                                 FlightControllerError, FlightControllerTimeout, ModeChangeError)

# MAV_CMD ids of what MAVSDK's action plugin sends, for CommandRejected.command_id
COMMAND_IDS = {"COMPONENT_ARM_DISARM": 400, "NAV_TAKEOFF": 22, "NAV_LAND": 21,
               "DO_SET_MODE": 176}

_TEXT = {
    "COMMAND_DENIED": "the autopilot denied it (not allowed, or not possible right now)",
    "COMMAND_DENIED_LANDED_STATE_UNKNOWN": "the autopilot does not know whether it is landed",
    "COMMAND_DENIED_NOT_LANDED": "the vehicle is not landed",
    "UNSUPPORTED": "the autopilot does not support this command",
    "FAILED": "the autopilot tried and failed",
    "BUSY": "MAVSDK is busy with another command",
    "PARAMETER_ERROR": "a parameter could not be set",
    "INVALID_ARGUMENT": "MAVSDK rejected the arguments",
    "NO_SETPOINT_SET": "no offboard setpoint was set before starting offboard",
}
_NO_LINK = {"NO_SYSTEM", "CONNECTION_ERROR"}


def result_name(exc: Any) -> str:
    """The name of a MAVSDK error's result (``exc.result``), e.g. ``"COMMAND_DENIED"``."""
    result = getattr(exc, "result", None)
    return getattr(result, "name", str(result))


def command_error(command: str, exc: Any) -> FlightControllerError:
    """The client error for a failed MAVSDK action (``command`` is the MAV_CMD name)."""
    result = result_name(exc)
    if result == "TIMEOUT":
        return FlightControllerTimeout(
            f"{command}: no COMMAND_ACK within MAVSDK's retries (is the autopilot connected and "
            "the link two-way?)")
    if result in _NO_LINK:
        return FlightControllerConnectionError(f"{command}: MAVSDK has no link to the autopilot "
                                               f"({result})")
    code = int(getattr(exc, "result", 0))
    return CommandRejected(command, COMMAND_IDS.get(command, -1), result, code,
                           _TEXT.get(result, "unknown result"))


def mode_error(requested: str, observed: str | None, exc: Any) -> ModeChangeError:
    """The client error for a refused mode change (offboard start/stop, hold, land)."""
    result = result_name(exc)
    return ModeChangeError(requested, observed, result, _TEXT.get(result, str(exc)))
