"""Opens a flight controller by URL, importing only the chosen backend."""

from __future__ import annotations

import importlib
from typing import Any

from companion.clock import Clock
from companion.fc.base import FlightController
from companion.fc.url import parse_fc_url

# name -> (module, factory); a factory takes (endpoint, clock, **options)
BACKENDS = {"pymavlink": ("companion.fc.pymavlink_backend", "open_pymavlink"),
            "mavsdk": ("companion.fc.mavsdk_backend", "open_mavsdk")}


def open_flight_controller(url: str, clock: Clock, *, backend: str = "pymavlink",
                           **options: Any) -> FlightController:
    """A flight controller on ``url`` (MAVSDK-style), not yet connected: call ``connect()``.

    The link is opened here (a UDP port bound, a TCP connection made), so ``local_port`` is
    known at once. A bad URL or backend name is a ValueError; an unopenable link a
    FlightControllerConnectionError. ``options`` go to the backend (docs/flight_controller.md).
    """
    endpoint = parse_fc_url(url)
    if backend not in BACKENDS:
        raise ValueError(f"unknown flight-controller backend {backend!r}; "
                         f"choose from {', '.join(sorted(BACKENDS))}")
    module_name, factory_name = BACKENDS[backend]
    factory = getattr(importlib.import_module(module_name), factory_name)
    return factory(endpoint, clock, **options)
