"""A scripted MAVLink autopilot on a real loopback UDP socket, for wire-level client tests.

It speaks real MAVLink 2 (pymavlink's codec) and steps in lockstep with the client's clock, so a
test can script what the built-in vehicle never does (an IN_PROGRESS ACK, an ACK meant for
another ground station, no ACK at all) and read back exactly what the client put on the wire.
"""

from __future__ import annotations

import socket
from collections.abc import Callable

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.clock import LockstepClock
from companion.fc import open_flight_controller

PX4_LOITER = (4 << 16) | (3 << 24)


class ScriptedAutopilot:
    def __init__(self, client_port: int, autopilot: int = mavlink.MAV_AUTOPILOT_PX4,
                 custom_mode: int = PX4_LOITER, system: int = 1, component: int = 1) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(("127.0.0.1", client_port))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(self, system, component)
        self.autopilot = autopilot
        self.custom_mode = custom_mode
        self.armed = False
        self.heartbeats = True
        self.switch_modes = True  # obey an accepted DO_SET_MODE in the next HEARTBEAT
        self.results: dict[int, int | None] = {}  # command -> result (None: never answer)
        self.lost_acks: set[int] = set()  # commands obeyed whose ACK the link then loses
        self.before_ack: Callable[[mavlink.MAVLink_command_long_message], None] | None = None
        self.received: list[tuple[float, mavlink.MAVLink_message]] = []
        self.t = 0.0
        self._last_heartbeat = -1.0

    def write(self, data: bytes) -> None:
        self.sock.send(data)

    def send_heartbeat(self) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
            mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, self.autopilot, base,
                                self.custom_mode, mavlink.MAV_STATE_STANDBY)

    def step(self, dt: float) -> None:
        self.t += dt
        if self.heartbeats and self.t - self._last_heartbeat >= 1.0:
            self.send_heartbeat()
            self._last_heartbeat = self.t
        while True:
            try:
                data = self.sock.recv(65535)
            except (BlockingIOError, ConnectionRefusedError):
                break
            for msg in self.mav.parse_buffer(data) or ():
                self.received.append((self.t, msg))
                if msg.get_type() == "COMMAND_LONG":
                    self._answer(msg)

    def _answer(self, msg) -> None:
        result = self.results.get(msg.command, mavlink.MAV_RESULT_ACCEPTED)
        if result is None:
            return
        if self.before_ack:
            self.before_ack(msg)
        if result == mavlink.MAV_RESULT_ACCEPTED:
            if msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = msg.param1 == 1
            elif msg.command == mavlink.MAV_CMD_DO_SET_MODE and self.switch_modes:
                if self.autopilot == mavlink.MAV_AUTOPILOT_PX4:
                    self.custom_mode = (int(msg.param2) << 16) | (int(msg.param3) << 24)
                else:
                    self.custom_mode = int(msg.param2)
        if msg.command in self.lost_acks:
            return
        self.mav.command_ack_send(msg.command, result, 0, 0, msg.get_srcSystem(),
                                  msg.get_srcComponent())

    def messages(self, kind: str) -> list[tuple[float, mavlink.MAVLink_message]]:
        return [(t, m) for t, m in self.received if m.get_type() == kind]

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def scripted():
    """(make, ...) -> (fc, autopilot): a lockstep client connected to a scripted autopilot."""
    opened = []

    def make(autopilot: int = mavlink.MAV_AUTOPILOT_PX4, custom_mode: int = PX4_LOITER,
             connect: bool = True, **options):
        peer: list[ScriptedAutopilot] = []
        clock = LockstepClock(lambda dt: peer[0].step(dt), tick_s=0.01)
        fc = open_flight_controller("udpin://127.0.0.1:0", clock, **options)
        peer.append(ScriptedAutopilot(fc.local_port, autopilot, custom_mode))
        opened.append((fc, peer[0]))
        if connect:
            fc.connect(timeout_s=3.0)
        return fc, peer[0]

    yield make
    for fc, peer in opened:
        fc.close()
        peer.close()


@pytest.fixture
def make_pair():
    """``make_pair(autopilot="px4", **client_options)`` -> (client, built-in vehicle), closed
    after the test."""
    from vehicle_flight import open_pair

    opened = []

    def make(autopilot: str = "px4", **options):
        opened.append(open_pair(autopilot, **options))
        return opened[-1]

    yield make
    for fc, vehicle in opened:
        fc.close()
        vehicle.close()
