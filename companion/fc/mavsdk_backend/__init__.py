"""The MAVSDK backend of the flight-controller client (PX4); MAVSDK objects stay in here.

Chosen with ``open_flight_controller(url, clock, backend="mavsdk")`` (``--fc-backend mavsdk``);
imported only then, since importing ``mavsdk`` has side effects. See docs/mavsdk_backend.md.
"""

from __future__ import annotations

import dataclasses
import logging
import socket
from typing import Any

from mavsdk import LogLevel, log_subscribe
from mavsdk.asyncio import Configuration, Mavsdk, MavsdkConnectionError

from companion.clock import Clock
from companion.fc.errors import FlightControllerConnectionError
from companion.fc.mavsdk_backend.client import MavsdkFlightController
from companion.fc.mavsdk_backend.runner import LoopThread
from companion.fc.url import FcEndpoint

__all__ = ["MavsdkFlightController", "mavsdk_url", "open_mavsdk"]

MAV_COMP_ID_ONBOARD_COMPUTER = 191

_mavsdk_log = logging.getLogger(__name__ + ".mavsdk")
_LEVELS = {LogLevel.DEBUG: logging.DEBUG, LogLevel.INFO: logging.INFO,
           LogLevel.WARN: logging.WARNING, LogLevel.ERROR: logging.ERROR}


def _to_logging(level: LogLevel, message: str, file: str | None, line: int) -> bool:
    """MAVSDK's own log lines into Python logging (it would print them to stdout)."""
    _mavsdk_log.log(_LEVELS.get(level, logging.INFO), "%s (%s:%d)", message, file, line)
    return True  # handled: MAVSDK prints nothing itself


def mavsdk_url(endpoint: FcEndpoint) -> str:
    """The connection URL MAVSDK 4 understands for ``endpoint`` (TCP clients are tcpout://)."""
    if endpoint.scheme == "serial":
        return f"serial://{endpoint.device}:{endpoint.baudrate}"
    scheme = "tcpout" if endpoint.scheme == "tcp" else endpoint.scheme
    return str(dataclasses.replace(endpoint, scheme=scheme))


def _free_udp_port(host: str) -> int:
    """A UDP port free on ``host`` right now (MAVSDK cannot bind port 0 and say which it got)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET,
                       socket.SOCK_DGRAM) as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


def open_mavsdk(endpoint: FcEndpoint, clock: Clock, *, connect_timeout_s: float = 5.0,
                source_system: int = 245, source_component: int = MAV_COMP_ID_ONBOARD_COMPUTER,
                **options: Any) -> MavsdkFlightController:
    """Start MAVSDK on its own event-loop thread and add the connection (a UDP port is bound,
    a TCP connection made, within ``connect_timeout_s``); ``connect()`` then finds the autopilot.

    ``udpin://HOST:0`` gets a free port picked here (``local_port``); with udpout, TCP and serial
    ``local_port`` is None (MAVSDK does not report its local port).
    """
    local_port = None
    if endpoint.scheme == "udpin":
        if endpoint.port == 0:
            try:
                endpoint = dataclasses.replace(endpoint, port=_free_udp_port(endpoint.host))
            except OSError as exc:
                raise FlightControllerConnectionError(
                    f"cannot bind a UDP port on {endpoint.host}: {exc}") from exc
        local_port = endpoint.port
    url = mavsdk_url(endpoint)
    log_subscribe(_to_logging)  # process-wide; idempotent
    runner = LoopThread()
    try:
        config = Configuration.create_manual(source_system, source_component, True)
        mavsdk = Mavsdk(config)

        async def add_connection() -> None:
            await mavsdk.add_any_connection(url)

        try:
            runner.run(add_connection(), connect_timeout_s)
        except MavsdkConnectionError as exc:
            mavsdk.destroy()
            raise FlightControllerConnectionError(f"MAVSDK cannot open {url}: {exc}") from exc
        except TimeoutError as exc:
            mavsdk.destroy()
            raise FlightControllerConnectionError(
                f"MAVSDK could not open {url} within {connect_timeout_s:g} s") from exc
        try:
            return MavsdkFlightController(runner, mavsdk, clock, name=str(endpoint),
                                          local_port=local_port, **options)
        except BaseException:
            mavsdk.destroy()
            raise
    except BaseException:
        runner.close()
        raise
