"""Transports of the vehicle's MAVLink endpoint, chosen by URL. Non-blocking; bytes only.

- ``udpout:HOST:PORT`` (PX4 SITL's offboard link style): send to HOST:PORT from an ephemeral
  local port; answers come back to that port. Default ``udpout:127.0.0.1:14540``.
- ``udpin:HOST:PORT``: bind HOST:PORT and reply to whoever sent last (nothing is sent before
  a peer has spoken).
- ``tcpin:HOST:PORT`` (ArduPilot SITL's ``tcp:5760`` style): listen, serve one client at a
  time (a new one replaces the old); nothing is sent while no client is connected.
``scheme://`` spellings are accepted too. UDP links hand back whole datagrams
(``is_stream`` False); TCP hands back chunks of a byte stream (``is_stream`` True).
"""

from __future__ import annotations

import ipaddress
import logging
import socket
from dataclasses import dataclass

from sitl.vehicle.errors import VehicleConfigError

logger = logging.getLogger(__name__)

_MAX_DATAGRAM = 65535


@dataclass(frozen=True)
class LinkAddress:
    mode: str   # "udpout" | "udpin" | "tcpin"
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"


def parse_link_url(url: str) -> LinkAddress:
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in ("udpout", "udpin", "tcpin"):
        raise VehicleConfigError(f"unsupported MAVLink URL {url!r}: use udpout:HOST:PORT, "
                                 "udpin:HOST:PORT or tcpin:HOST:PORT")
    rest = rest.removeprefix("//")
    host, sep, port_text = rest.rpartition(":")
    try:
        port = int(port_text)
        ipaddress.ip_address(host)
    except ValueError:
        raise VehicleConfigError(
            f"bad MAVLink URL {url!r}: expected a numeric IPv4 address and a port") from None
    if not sep or not 0 <= port <= 65535 or (scheme == "udpout" and port == 0):
        raise VehicleConfigError(f"bad port in MAVLink URL {url!r}")
    return LinkAddress(scheme, host, port)


def open_link(address: LinkAddress) -> "UdpLink | TcpServerLink":
    return TcpServerLink(address) if address.mode == "tcpin" else UdpLink(address)


class UdpLink:
    """A non-blocking UDP socket that knows where to send."""

    is_stream = False
    connected = True  # datagrams need no connection

    def __init__(self, address: LinkAddress) -> None:
        self.address = address
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if address.mode == "udpin":
                self._sock.bind((address.host, address.port))
                self._peer: tuple[str, int] | None = None
            else:
                loopback = ipaddress.ip_address(address.host).is_loopback
                self._sock.bind(("127.0.0.1" if loopback else "0.0.0.0", 0))
                self._peer = (address.host, address.port)
            self._sock.setblocking(False)
        except OSError:
            self._sock.close()
            raise
        self.send_errors = 0

    @property
    def local_address(self) -> tuple[str, int]:
        return self._sock.getsockname()

    def fileno(self) -> int:
        return self._sock.fileno()

    def receive_all(self) -> list[bytes]:
        """Every datagram waiting now (never blocks)."""
        out = []
        while True:
            try:
                data, sender = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                continue  # ICMP port unreachable from an earlier send: nobody listens yet
            if self.address.mode == "udpin":
                self._peer = sender
            out.append(data)

    def write(self, data: bytes) -> None:
        if self._peer is None:
            return
        try:
            self._sock.sendto(data, self._peer)
        except (BlockingIOError, ConnectionRefusedError):
            self.send_errors += 1  # no listener or a full buffer: telemetry is lossy, go on
        except OSError as exc:
            self.send_errors += 1
            logger.debug("send failed: %s", exc)

    def close(self) -> None:
        self._sock.close()


class TcpServerLink:
    """A listening TCP socket with at most one client; ``connection_count`` tells reconnects."""

    is_stream = True

    def __init__(self, address: LinkAddress) -> None:
        self.address = address
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._server.bind((address.host, address.port))
            self._server.listen(1)
            self._server.setblocking(False)
        except OSError:
            self._server.close()
            raise
        self._client: socket.socket | None = None
        self.connection_count = 0
        self.send_errors = 0

    @property
    def local_address(self) -> tuple[str, int]:
        return self._server.getsockname()

    @property
    def connected(self) -> bool:
        self._accept()
        return self._client is not None

    def _accept(self) -> None:
        try:
            client, peer = self._server.accept()
        except (BlockingIOError, InterruptedError):
            return
        if self._client is not None:
            self._client.close()
        client.setblocking(False)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client = client
        self.connection_count += 1
        logger.info("MAVLink client connected from %s:%d", *peer)

    def _drop_client(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None
            logger.info("MAVLink client disconnected")

    def receive_all(self) -> list[bytes]:
        self._accept()
        out = []
        while self._client is not None:
            try:
                data = self._client.recv(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self._drop_client()
                break
            if not data:
                self._drop_client()
                break
            out.append(data)
        return out

    def write(self, data: bytes) -> None:
        if self._client is None:
            return
        try:
            self._client.sendall(data)
        except BlockingIOError:
            self.send_errors += 1  # the client reads too slowly: drop telemetry, never block
        except OSError:
            self.send_errors += 1
            self._drop_client()

    def close(self) -> None:
        self._drop_client()
        self._server.close()
