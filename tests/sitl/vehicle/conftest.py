"""Shared helpers: a raw pymavlink client on loopback UDP, driving the vehicle in lockstep."""

from __future__ import annotations

import math
import socket
from collections.abc import Callable, Iterator

import pytest
from pymavlink import mavutil

from sitl.vehicle import SimulatedVehicle, VehicleParams

NAN = float("nan")


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LockstepClient:
    """A pymavlink ground station (udpin) and the vehicle it talks to, stepped together."""

    def __init__(self, vehicle: SimulatedVehicle, connection: mavutil.mavfile) -> None:
        self.vehicle = vehicle
        self.mav = connection
        self.received: list = []

    def run(self, seconds: float, tick_s: float = 0.01) -> list:
        """Advance the vehicle ``seconds`` in ticks, collecting what arrives; returns it."""
        got = []
        for _ in range(max(1, round(seconds / tick_s))):
            self.vehicle.advance(tick_s)
            got.extend(self.drain())
        self.received.extend(got)
        return got

    def drain(self) -> list:
        out = []
        while (msg := self.mav.recv_msg()) is not None:
            if msg.get_type() != "BAD_DATA":
                out.append(msg)
        return out

    def run_until(self, predicate: Callable[[], bool], timeout_s: float,
                  tick_s: float = 0.01) -> float:
        """Step until ``predicate()``; returns the simulated time then (fails on timeout)."""
        end = self.vehicle.time_s + timeout_s
        while not predicate():
            assert self.vehicle.time_s < end, f"timed out after {timeout_s} s simulated"
            self.run(tick_s, tick_s)
        return self.vehicle.time_s

    def command(self, command: int, *params: float, use_int: bool = False) -> int:
        """Send a COMMAND_LONG (or COMMAND_INT) and return the ACK's result."""
        p = list(params) + [0.0] * (7 - len(params))
        if use_int:
            self.mav.mav.command_int_send(1, 1, 0, command, 0, 0, p[0], p[1], p[2], p[3],
                                          int(p[4] * 1e7), int(p[5] * 1e7), p[6])
        else:
            self.mav.mav.command_long_send(1, 1, command, 0, *p)
        for _ in range(20):
            for msg in self.run(0.01):
                if msg.get_type() == "COMMAND_ACK" and msg.command == command:
                    return msg.result
        raise AssertionError(f"no COMMAND_ACK for command {command}")

    def heartbeat(self):
        """The autopilot's latest HEARTBEAT (after letting at least one arrive)."""
        before = len(self.received)

        def autopilot_beats() -> list:
            return [m for m in self.received[before:]
                    if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]

        self.run_until(lambda: bool(autopilot_beats()), 2.0)
        return autopilot_beats()[-1]

    def send_body_velocity(self, forward: float, right: float, down: float, yaw_rate: float,
                           frame: int = mavutil.mavlink.MAV_FRAME_BODY_NED) -> None:
        mask = 0b0000_0101_1100_0111  # use vx, vy, vz, yaw rate
        self.mav.mav.set_position_target_local_ned_send(
            0, 1, 1, frame, mask, 0, 0, 0, forward, right, down, 0, 0, 0, 0, yaw_rate)

    def stream_velocity(self, seconds: float, forward: float, right: float, down: float,
                        yaw_rate: float, frame: int = mavutil.mavlink.MAV_FRAME_BODY_NED,
                        rate_hz: float = 20.0) -> None:
        for _ in range(max(1, round(seconds * rate_hz))):
            self.send_body_velocity(forward, right, down, yaw_rate, frame)
            self.run(1.0 / rate_hz)


def connect(autopilot: str = "px4", params: VehicleParams | None = None, seed: int = 0,
            stream_rates_hz: dict | None = None) -> Iterator[LockstepClient]:
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    vehicle = SimulatedVehicle(params, autopilot=autopilot,
                               mavlink_url=f"udpout:127.0.0.1:{port}", seed=seed,
                               stream_rates_hz=stream_rates_hz)
    with vehicle:
        client = LockstepClient(vehicle, conn)
        client.run(0.05)  # the first datagrams tell the udpin side where the vehicle is
        if autopilot == "ardupilot":
            client.mav.mav.heartbeat_send(6, 8, 0, 0, 0)
        yield client
    conn.close()


@pytest.fixture
def px4() -> Iterator[LockstepClient]:
    yield from connect("px4")


@pytest.fixture
def ardupilot() -> Iterator[LockstepClient]:
    # Shorter EKF/arming waits keep the suite fast; the defaults are tested separately.
    params = VehicleParams(ardupilot_arm_ready_after_s=6.0, ardupilot_ekf_origin_after_s=3.0)
    yield from connect("ardupilot", params)


def horizontal_speed(vehicle: SimulatedVehicle) -> float:
    vn, ve, _ = vehicle.velocity_ned
    return math.hypot(vn, ve)
