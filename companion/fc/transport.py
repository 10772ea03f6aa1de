"""Byte links to a flight controller: UDP (listen or send), TCP client, serial port.

Links move bytes only: ``read()`` returns the chunks that have arrived (none: an empty list) and
never blocks; ``write()`` sends one chunk. Framing and parsing belong to the backend; a UDP link
keeps datagram boundaries (``datagrams = True``, one chunk per datagram), so the parser can start
afresh on each and a corrupt datagram cannot swallow the packets of the next.
"""

from __future__ import annotations

import logging
import socket
from abc import ABC, abstractmethod

from companion.fc.errors import FlightControllerConnectionError
from companion.fc.url import FcEndpoint

logger = logging.getLogger(__name__)

_RECV_BUFFER_BYTES = 1 << 20  # a lockstep burst between two polls must not overflow the socket
_MAX_DATAGRAM = 65535
_MAX_DATAGRAMS_PER_READ = 4096  # keeps one poll bounded under a flood


class Transport(ABC):
    local_port: int | None = None
    datagrams = False  # True: each chunk read is one whole datagram

    @abstractmethod
    def read(self) -> list[bytes]:
        """Everything received so far as chunks, without blocking ([] when nothing)."""

    @abstractmethod
    def write(self, data: bytes) -> None: ...

    @abstractmethod
    def close(self) -> None: ...


class _UdpTransport(Transport):
    datagrams = True

    def __init__(self, sock: socket.socket) -> None:
        sock.setblocking(False)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, _RECV_BUFFER_BYTES)
        self._sock = sock
        self.local_port = sock.getsockname()[1]

    def read(self) -> list[bytes]:
        chunks = []
        for _ in range(_MAX_DATAGRAMS_PER_READ):
            try:
                data, address = self._sock.recvfrom(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # ICMP port unreachable: the peer is not up yet
                continue
            self._received_from(address)
            chunks.append(data)
        return chunks

    def _received_from(self, address: tuple) -> None:
        """Hook for the listening side, which answers whoever spoke last."""

    def close(self) -> None:
        self._sock.close()


class UdpInTransport(_UdpTransport):
    """Listens on HOST:PORT and sends to the address the last datagram came from."""

    def __init__(self, host: str, port: int) -> None:
        sock = socket.socket(_family(host), socket.SOCK_DGRAM)
        try:
            sock.bind((host, port))
        except OSError as exc:
            sock.close()
            raise FlightControllerConnectionError(
                f"cannot listen on udpin://{host}:{port}: {exc.strerror or exc}") from exc
        super().__init__(sock)
        self._peer: tuple | None = None

    def _received_from(self, address: tuple) -> None:
        self._peer = address

    def write(self, data: bytes) -> None:
        if self._peer is None:  # nobody has spoken yet: nowhere to send
            return
        try:
            self._sock.sendto(data, self._peer)
        except (BlockingIOError, ConnectionRefusedError):
            logger.debug("udpin: dropped %d bytes to %s", len(data), self._peer)


class UdpOutTransport(_UdpTransport):
    """Sends to HOST:PORT (a listening autopilot or simulator) from an ephemeral local port."""

    def __init__(self, host: str, port: int) -> None:
        sock = socket.socket(_family(host), socket.SOCK_DGRAM)
        try:
            sock.connect((host, port))  # fixes the peer and picks the local port
        except OSError as exc:
            sock.close()
            raise FlightControllerConnectionError(
                f"cannot open udpout://{host}:{port}: {exc.strerror or exc}") from exc
        super().__init__(sock)

    def write(self, data: bytes) -> None:
        try:
            self._sock.send(data)
        except (BlockingIOError, ConnectionRefusedError):
            logger.debug("udpout: dropped %d bytes", len(data))


class TcpTransport(Transport):
    """A TCP client (ArduPilot SITL serves MAVLink on 5760)."""

    def __init__(self, host: str, port: int, connect_timeout_s: float) -> None:
        self._url = f"tcp://{host}:{port}"
        try:
            sock = socket.create_connection((host, port), timeout=connect_timeout_s)
        except OSError as exc:
            raise FlightControllerConnectionError(
                f"cannot connect to {self._url}: {exc.strerror or exc}") from exc
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._sock = sock

    def read(self) -> list[bytes]:
        chunks = []
        while True:
            try:
                data = self._sock.recv(_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                raise FlightControllerConnectionError(
                    f"{self._url}: link lost: {exc.strerror or exc}") from exc
            if not data:
                raise FlightControllerConnectionError(f"{self._url}: closed by the peer")
            chunks.append(data)
        return chunks

    def write(self, data: bytes) -> None:
        try:
            self._sock.sendall(data)
        except BlockingIOError:
            logger.warning("%s: send buffer full, dropped %d bytes", self._url, len(data))
        except OSError as exc:
            raise FlightControllerConnectionError(
                f"{self._url}: link lost: {exc.strerror or exc}") from exc

    def close(self) -> None:
        self._sock.close()


class SerialTransport(Transport):
    """A serial port (USB CDC of a flight controller, a telemetry radio, a pseudo-terminal)."""

    def __init__(self, device: str, baudrate: int) -> None:
        import serial  # pyserial, only when a serial link is asked for

        self._url = f"serial://{device}:{baudrate}"
        self._error = serial.SerialException
        try:
            self._port = serial.Serial(device, baudrate, timeout=0, write_timeout=1.0)
        except (serial.SerialException, OSError) as exc:
            raise FlightControllerConnectionError(f"cannot open {self._url}: {exc}") from exc

    def read(self) -> list[bytes]:
        try:
            data = self._port.read(self._port.in_waiting or 1)
        except (self._error, OSError) as exc:
            raise FlightControllerConnectionError(f"{self._url}: link lost: {exc}") from exc
        return [data] if data else []

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except (self._error, OSError) as exc:
            raise FlightControllerConnectionError(f"{self._url}: link lost: {exc}") from exc

    def close(self) -> None:
        self._port.close()


def open_transport(endpoint: FcEndpoint, *, connect_timeout_s: float = 5.0) -> Transport:
    """Open the link an endpoint names (TCP connects here, bounded by ``connect_timeout_s``)."""
    if endpoint.scheme == "udpin":
        return UdpInTransport(endpoint.host, endpoint.port)
    if endpoint.scheme == "udpout":
        return UdpOutTransport(endpoint.host, endpoint.port)
    if endpoint.scheme == "tcp":
        return TcpTransport(endpoint.host, endpoint.port, connect_timeout_s)
    if endpoint.scheme == "serial":
        return SerialTransport(endpoint.device, endpoint.baudrate)
    raise ValueError(f"no transport for scheme {endpoint.scheme!r}")


def _family(host: str) -> socket.AddressFamily:
    return socket.AF_INET6 if ":" in host else socket.AF_INET
