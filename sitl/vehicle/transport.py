"""UDP datagram transport of the vehicle's MAVLink endpoint, chosen by URL.

- ``udpout:HOST:PORT`` (PX4 SITL's offboard link style): send to HOST:PORT from an ephemeral
  local port; answers come back to that port. Default ``udpout:127.0.0.1:14540``.
- ``udpin:HOST:PORT``: bind HOST:PORT and reply to whoever sent last (nothing is sent before
  a peer has spoken).
``udpout://`` / ``udpin://`` spellings are accepted too. Non-blocking; moves bytes only.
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
    mode: str   # "udpout" | "udpin"
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"


def parse_link_url(url: str) -> LinkAddress:
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in ("udpout", "udpin"):
        raise VehicleConfigError(
            f"unsupported MAVLink URL {url!r}: use udpout:HOST:PORT or udpin:HOST:PORT")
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


class UdpLink:
    """A non-blocking UDP socket that knows where to send."""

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
