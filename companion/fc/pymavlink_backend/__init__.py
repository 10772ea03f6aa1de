"""The pymavlink backend of the flight-controller client; pymavlink objects stay in here."""

from __future__ import annotations

import dataclasses
from typing import Any

from companion.clock import Clock
from companion.fc.pymavlink_backend.client import PymavlinkFlightController
from companion.fc.transport import open_transport
from companion.fc.url import FcEndpoint

__all__ = ["PymavlinkFlightController", "open_pymavlink"]


def open_pymavlink(endpoint: FcEndpoint, clock: Clock, *, connect_timeout_s: float = 5.0,
                   **options: Any) -> PymavlinkFlightController:
    """Open the link (TCP connects now, bounded by ``connect_timeout_s``) and wrap it."""
    transport = open_transport(endpoint, connect_timeout_s=connect_timeout_s)
    if endpoint.port == 0:  # name the port actually bound, for messages and logs
        endpoint = dataclasses.replace(endpoint, port=transport.local_port)
    try:
        return PymavlinkFlightController(transport, clock, name=str(endpoint), **options)
    except BaseException:
        transport.close()
        raise
