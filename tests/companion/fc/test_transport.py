import os
import socket
import time

import pytest

from companion.fc.errors import FlightControllerConnectionError
from companion.fc.transport import open_transport
from companion.fc.url import parse_fc_url


def read_until(transport, expected: int) -> bytes:
    data = b""
    for _ in range(1000):
        data += b"".join(transport.read())
        if len(data) >= expected:
            break
        time.sleep(0.002)  # loopback delivery is quick but not instantaneous
    return data


def test_udpin_answers_whoever_spoke_last_and_udpout_reaches_it() -> None:
    listener = open_transport(parse_fc_url("udpin://127.0.0.1:0"))
    sender = open_transport(parse_fc_url(f"udpout://127.0.0.1:{listener.local_port}"))
    try:
        assert listener.local_port and sender.local_port and listener.read() == []
        listener.write(b"lost")  # nobody has spoken yet: dropped, no error
        sender.write(b"hello")
        assert read_until(listener, 5) == b"hello"
        sender.write(b"one")
        sender.write(b"two")
        chunks: list[bytes] = []
        for _ in range(1000):
            chunks += listener.read()
            if len(chunks) >= 2:
                break
            time.sleep(0.002)
        assert chunks == [b"one", b"two"]  # datagram boundaries kept
        listener.write(b"back")
        assert read_until(sender, 4) == b"back"
    finally:
        listener.close()
        sender.close()


def test_udpin_port_in_use_is_a_connection_error() -> None:
    first = open_transport(parse_fc_url("udpin://127.0.0.1:0"))
    try:
        with pytest.raises(FlightControllerConnectionError, match="cannot listen"):
            open_transport(parse_fc_url(f"udpin://127.0.0.1:{first.local_port}"))
    finally:
        first.close()


def test_udpout_before_the_peer_listens_does_not_raise() -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nobody listens there now: ICMP port unreachable comes back
    sender = open_transport(parse_fc_url(f"udpout://127.0.0.1:{port}"))
    try:
        sender.write(b"x")
        sender.write(b"y")
        assert sender.read() == []
    finally:
        sender.close()


def test_tcp_round_trip_and_peer_close() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    client = open_transport(parse_fc_url(f"tcp://127.0.0.1:{port}"), connect_timeout_s=2.0)
    peer, _ = server.accept()
    try:
        client.write(b"ping")
        assert peer.recv(4) == b"ping"
        peer.sendall(b"pong")
        assert read_until(client, 4) == b"pong"
        peer.close()
        with pytest.raises(FlightControllerConnectionError, match="closed by the peer"):
            for _ in range(1000):
                client.read()
    finally:
        client.close()
        server.close()


def test_tcp_refused_is_a_connection_error() -> None:
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]
    server.close()
    with pytest.raises(FlightControllerConnectionError, match=f"cannot connect to tcp://127.0.0.1:{port}"):
        open_transport(parse_fc_url(f"tcp://127.0.0.1:{port}"), connect_timeout_s=1.0)


def test_serial_on_a_real_pseudo_terminal() -> None:
    master, slave = os.openpty()
    link = open_transport(parse_fc_url(f"serial://{os.ttyname(slave)}:921600"))
    try:
        os.write(master, b"\xfd\x09abc")
        assert read_until(link, 5) == b"\xfd\x09abc"
        link.write(b"out")
        assert os.read(master, 3) == b"out"
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def test_missing_serial_device_is_a_connection_error() -> None:
    with pytest.raises(FlightControllerConnectionError, match="cannot open serial:///dev/nonexist"):
        open_transport(parse_fc_url("serial:///dev/nonexistent-fc:57600"))
