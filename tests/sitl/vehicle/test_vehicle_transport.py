"""MAVLink URLs and the UDP link."""

from __future__ import annotations

import socket

import pytest

from conftest import free_udp_port
from sitl.vehicle import SimulatedVehicle
from sitl.vehicle.errors import VehicleConfigError
from sitl.vehicle.transport import LinkAddress, UdpLink, parse_link_url


@pytest.mark.parametrize("url, expected", [
    ("udpout:127.0.0.1:14540", LinkAddress("udpout", "127.0.0.1", 14540)),
    ("udpout://127.0.0.1:14550", LinkAddress("udpout", "127.0.0.1", 14550)),
    ("udpin:0.0.0.0:14560", LinkAddress("udpin", "0.0.0.0", 14560)),
])
def test_urls_parse(url, expected):
    assert parse_link_url(url) == expected


@pytest.mark.parametrize("url", ["tcp:127.0.0.1:5760", "tcpout:127.0.0.1:5760",
                                 "udpout:localhost:14540", "udpout:127.0.0.1", "udpout:127.0.0.1:0",
                                 "udpin:127.0.0.1:70000", "serial:/dev/ttyUSB0"])
def test_bad_urls_give_a_one_line_error(url):
    with pytest.raises(VehicleConfigError, match="MAVLink URL"):
        parse_link_url(url)
    with pytest.raises(ValueError):  # the CLI maps ValueError to a one-line error
        SimulatedVehicle(mavlink_url=url)


def test_udpout_binds_loopback_and_udpin_answers_the_last_sender():
    out = UdpLink(parse_link_url(f"udpout:127.0.0.1:{free_udp_port()}"))
    assert out.local_address[0] == "127.0.0.1"
    out.write(b"nobody listens")  # an unreachable port is not an error
    out.close()
    port = free_udp_port()
    link = UdpLink(parse_link_url(f"udpin:127.0.0.1:{port}"))
    link.write(b"before anyone spoke")  # dropped: no peer yet
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as peer:
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(1.0)
        peer.sendto(b"hello", ("127.0.0.1", port))
        for _ in range(100):
            if got := link.receive_all():
                break
        assert got == [b"hello"]
        link.write(b"reply")
        assert peer.recvfrom(100)[0] == b"reply"
    link.close()


def test_advance_before_open_is_refused_but_no_link_needs_no_open():
    vehicle = SimulatedVehicle(mavlink_url=f"udpout:127.0.0.1:{free_udp_port()}")
    with pytest.raises(RuntimeError, match="open"):
        vehicle.advance(0.1)
    offline = SimulatedVehicle(mavlink_url=None)
    offline.advance(0.1)
    assert offline.time_s == pytest.approx(0.1)
    with pytest.raises(ValueError):
        offline.advance(float("nan"))


def test_stream_rate_overrides_are_checked_in_the_constructor():
    with pytest.raises(ValueError, match="unknown telemetry stream"):
        SimulatedVehicle(mavlink_url=None, stream_rates_hz={"VFR_HUD": 4.0})
    with pytest.raises(ValueError, match=">= 0 Hz"):
        SimulatedVehicle(mavlink_url=None, stream_rates_hz={"ATTITUDE": -1.0})
    with pytest.raises(ValueError, match="personality"):
        SimulatedVehicle(mavlink_url=None, autopilot="betaflight")


def test_tcpin_serves_a_pymavlink_tcp_client_like_ardupilot_sitl():
    from pymavlink import mavutil

    M = mavutil.mavlink
    port = free_udp_port()  # a free port number; TCP and UDP spaces are separate
    with SimulatedVehicle(autopilot="ardupilot", mavlink_url=f"tcpin:127.0.0.1:{port}") as v:
        v.advance(0.1)  # nobody connected: nothing to send, nothing breaks
        client = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255)
        try:
            got = []
            for _ in range(150):
                v.advance(0.01)
                while (msg := client.recv_msg()) is not None:
                    got.append(msg)
            assert any(m.get_type() == "HEARTBEAT" for m in got)
            # Two commands in one TCP write: the stream parser splits them.
            client.mav.command_long_send(1, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                         M.MAVLINK_MSG_ID_ATTITUDE, 100_000, 0, 0, 0, 0, 0)
            client.mav.command_long_send(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0,
                                         M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
            got = []
            for _ in range(100):
                v.advance(0.01)
                while (msg := client.recv_msg()) is not None:
                    got.append(msg)
            acks = [m for m in got if m.get_type() == "COMMAND_ACK"]
            assert [a.result for a in acks] == [M.MAV_RESULT_ACCEPTED] * 2
            assert 8 <= sum(1 for m in got if m.get_type() == "ATTITUDE") <= 11
            assert any(m.get_type() == "AUTOPILOT_VERSION" for m in got)
        finally:
            client.close()
        for _ in range(5):
            v.advance(0.01)  # the client went away: the vehicle carries on
        assert not v.mavlink_connected


def test_a_second_link_serves_a_ground_station_alongside_the_companion():
    from pymavlink import mavutil

    from conftest import LockstepClient

    M = mavutil.mavlink
    ports = free_udp_port(), free_udp_port()
    clients = [mavutil.mavlink_connection(f"udpin:127.0.0.1:{p}", source_system=s)
               for p, s in zip(ports, (255, 254))]
    vehicle = SimulatedVehicle(mavlink_url=f"udpout:127.0.0.1:{ports[0]}",
                               extra_mavlink_urls=[f"udpout:127.0.0.1:{ports[1]}"])
    with vehicle:
        companion, gcs = (LockstepClient(vehicle, c) for c in clients)
        heard = []
        for _ in range(40):
            companion.run(0.1)
            heard += gcs.drain()
        # The ground station hears everything too.
        assert sum(1 for m in heard if m.get_type() == "HEARTBEAT") >= 4
        assert sum(1 for m in heard if m.get_type() == "ATTITUDE") >= 390
        gcs.drain()
        assert companion.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        beat = [m for m in gcs.drain() if m.get_type() == "HEARTBEAT"
                and m.get_srcComponent() == 1][-1]
        assert beat.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0) == M.MAV_RESULT_ACCEPTED
        assert not vehicle.armed
        acks = [m for m in companion.drain() if m.get_type() == "COMMAND_ACK"]
        assert not acks  # each link gets the ACKs of its own commands
    for c in clients:
        c.close()
    with pytest.raises(ValueError, match="need a mavlink_url"):
        SimulatedVehicle(mavlink_url=None, extra_mavlink_urls=["udpout:127.0.0.1:14550"])
