"""Flight-controller connection URLs in MAVSDK's style, parsed into a small value type.

``udpin://HOST:PORT`` listens (port 0 = an ephemeral port), ``udpout://HOST:PORT`` sends to a
listener, ``tcp://HOST:PORT`` connects to a server (ArduPilot SITL's 5760),
``serial://DEVICE[:BAUD]`` opens a serial port (``serial:///dev/ttyACM0:921600``). ``udp://`` and
``tcpout://`` are accepted as MAVSDK's older spellings of ``udpin://`` and ``tcp://``.
"""

from __future__ import annotations

from dataclasses import dataclass

DEFAULT_BAUDRATE = 57600
_ALIASES = {"udp": "udpin", "tcpout": "tcp"}
_USAGE = ("expected udpin://HOST:PORT, udpout://HOST:PORT, tcp://HOST:PORT or "
          "serial://DEVICE[:BAUD]")


@dataclass(frozen=True, slots=True)
class FcEndpoint:
    """Where the flight controller is: a network address or a serial device."""

    scheme: str                 # "udpin" | "udpout" | "tcp" | "serial"
    host: str | None = None     # network schemes; "0.0.0.0" when udpin:// leaves it empty
    port: int | None = None
    device: str | None = None   # serial only
    baudrate: int | None = None

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"serial://{self.device}:{self.baudrate}"
        host = f"[{self.host}]" if self.host and ":" in self.host else self.host
        return f"{self.scheme}://{host}:{self.port}"


def parse_fc_url(url: str) -> FcEndpoint:
    """Parse a connection URL; a malformed one is a ValueError with a one-line message."""
    if not isinstance(url, str) or "://" not in url:
        raise ValueError(f"bad flight-controller URL {url!r}: {_USAGE}")
    scheme, rest = url.split("://", 1)
    scheme = _ALIASES.get(scheme.lower(), scheme.lower())
    if scheme == "serial":
        return _parse_serial(url, rest)
    if scheme not in ("udpin", "udpout", "tcp"):
        raise ValueError(f"bad flight-controller URL {url!r}: unknown scheme {scheme!r}; {_USAGE}")
    host, port = _split_host_port(url, rest)
    if not host:
        if scheme != "udpin":
            raise ValueError(f"bad flight-controller URL {url!r}: {scheme}:// needs a host")
        host = "0.0.0.0"
    if port == 0 and scheme != "udpin":
        raise ValueError(f"bad flight-controller URL {url!r}: port 0 is only valid for udpin://")
    return FcEndpoint(scheme, host=host, port=port)


def _split_host_port(url: str, rest: str) -> tuple[str, int]:
    if rest.startswith("["):  # IPv6 literal
        host, sep, tail = rest[1:].partition("]")
        if not sep or not tail.startswith(":"):
            raise ValueError(f"bad flight-controller URL {url!r}: {_USAGE}")
        port_text = tail[1:]
    else:
        host, sep, port_text = rest.rpartition(":")
        if not sep or ":" in host or "/" in host:
            raise ValueError(f"bad flight-controller URL {url!r}: {_USAGE}")
    return host, _parse_int(url, port_text, "port", 0, 65535)


def _parse_serial(url: str, rest: str) -> FcEndpoint:
    device, sep, baud_text = rest.rpartition(":")
    if not sep or not baud_text.isdigit():  # no baud rate given: the whole rest is the device
        device, baud = rest, DEFAULT_BAUDRATE
    else:
        baud = _parse_int(url, baud_text, "baud rate", 1, 100_000_000)
    if not device:
        raise ValueError(f"bad flight-controller URL {url!r}: serial:// needs a device")
    return FcEndpoint("serial", device=device, baudrate=baud)


def _parse_int(url: str, text: str, what: str, low: int, high: int) -> int:
    if not text.isdigit() or not low <= int(text) <= high:
        raise ValueError(
            f"bad flight-controller URL {url!r}: {what} must be an integer {low}-{high}, "
            f"got {text!r}"
        )
    return int(text)
