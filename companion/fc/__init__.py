"""The companion's flight-controller client: PX4 or ArduPilot over MAVLink, opened by URL.

    fc = open_flight_controller("udpin://127.0.0.1:14540", WallClock())
    fc.connect(); fc.wait_ready(); fc.arm(); fc.takeoff(5.0)

See docs/flight_controller.md.
"""

from companion.fc.base import FlightController
from companion.fc.errors import (CommandRejected, CommandTimeout, FlightControllerConnectionError,
                                 FlightControllerError, FlightControllerTimeout, ModeChangeError,
                                 NotConnectedError)
from companion.fc.factory import open_flight_controller
from companion.fc.telemetry import LandedState, Telemetry
from companion.fc.url import FcEndpoint, parse_fc_url

__all__ = [
    "CommandRejected", "CommandTimeout", "FcEndpoint", "FlightController",
    "FlightControllerConnectionError", "FlightControllerError", "FlightControllerTimeout",
    "LandedState", "ModeChangeError", "NotConnectedError", "Telemetry", "open_flight_controller",
    "parse_fc_url",
]
