"""Helpers for client tests against the built-in vehicle over its real UDP endpoint, in lockstep.

Shared by the pymavlink and MAVSDK test files; the ``make_pair`` fixture in conftest.py opens
(client, vehicle) pairs with :func:`open_pair` and closes them after the test.
"""

from __future__ import annotations

import math

import numpy as np

from companion.clock import LockstepClock
from companion.fc import FlightController, open_flight_controller
from sitl.vehicle.vehicle import SimulatedVehicle

TICK_S = 0.01


def open_pair(autopilot: str = "px4", seed: int = 3,
              **options) -> tuple[FlightController, SimulatedVehicle]:
    """A client on an ephemeral port and a vehicle sending to it; the clock steps the vehicle."""
    vehicles: list[SimulatedVehicle] = []
    clock = LockstepClock(lambda dt: vehicles[0].advance(dt), tick_s=TICK_S)
    fc = open_flight_controller("udpin://127.0.0.1:0", clock, **options)
    vehicle = SimulatedVehicle(autopilot=autopilot,
                               mavlink_url=f"udpout:127.0.0.1:{fc.local_port}", seed=seed)
    vehicle.open()
    vehicles.append(vehicle)
    return fc, vehicle


def fly_for(fc: FlightController, seconds: float,
            setpoint: tuple[float, float, float, float] | None = None) -> None:
    """The session's loop in small: poll every tick, renew ``setpoint`` at a DUT's 10 Hz."""
    end = fc.clock.now() + seconds
    next_setpoint = fc.clock.now()
    while fc.clock.now() < end:
        if setpoint is not None and fc.clock.now() >= next_setpoint:
            fc.send_velocity_body(*setpoint)
            next_setpoint += 0.1
        fc.clock.sleep(TICK_S)
        fc.poll()


def assert_direction(moved: np.ndarray, heading_rad: float) -> None:
    expected = np.array([math.cos(heading_rad), math.sin(heading_rad)])
    distance = float(np.linalg.norm(moved))
    assert distance > 0.5, f"barely moved: {moved}"
    assert float(moved @ expected) / distance > 0.95, f"moved {moved}, expected along {expected}"
