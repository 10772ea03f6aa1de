"""Whatever arrives on the link, the vehicle keeps flying: random bytes and random commands."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import mavutil

from conftest import connect

M = mavutil.mavlink
any_float = st.floats(allow_nan=True, allow_infinity=True, width=32)
COMMANDS = [M.MAV_CMD_COMPONENT_ARM_DISARM, M.MAV_CMD_NAV_TAKEOFF, M.MAV_CMD_NAV_LAND,
            M.MAV_CMD_DO_SET_MODE, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAV_CMD_GET_MESSAGE_INTERVAL,
            M.MAV_CMD_REQUEST_MESSAGE, 0, 1, 65535]
FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def test_random_datagrams_are_dropped_and_counted():
    for client in connect("px4"):
        v, sock = client.vehicle, client.mav.port

        @FUZZ
        @given(st.lists(st.binary(min_size=1, max_size=280), min_size=1, max_size=4))
        def check(datagrams):
            for data in datagrams:
                sock.sendto(data, v.mavlink_local_address)
            got = client.run(0.02)
            assert not any(m.get_type() == "COMMAND_ACK" for m in got)
            assert not v.armed

        check()
        assert v.mavlink_stats["malformed"] + v.mavlink_stats.get("unknown", 0) > 0


def test_random_commands_are_each_answered_once_and_never_crash():
    for client in connect("px4"):
        v = client.vehicle

        @FUZZ
        @given(st.sampled_from(COMMANDS), st.lists(any_float, min_size=7, max_size=7))
        def check(command, params):
            client.mav.mav.command_long_send(1, 1, command, 0, *params)
            acks = [m for m in client.run(0.02) if m.get_type() == "COMMAND_ACK"]
            assert [a.command for a in acks] == [command]
            assert all(math.isfinite(c) for c in v.pose.position_ned)

        check()
