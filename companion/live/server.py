"""The live page's web server: local only unless asked, no external assets, its own threads.

- ``GET /``: the page (page.html, everything inline);
- ``GET /api/state?since=N&version=V``: JSON, the samples numbered above N, once there is
  anything newer than version V (waiting up to a second);
- ``GET /frame.jpg``: the newest frame with the detector's overlay (its number in ``X-Frame-Seq``).
"""

from __future__ import annotations

import json
import logging
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlparse

from companion.live.state import LiveState
from protocol.errors import HilLandingError

log = logging.getLogger(__name__)

DEFAULT_ADDRESS = "127.0.0.1:8765"
LONG_POLL_S = 1.0


class LiveViewError(HilLandingError):
    """The live view cannot be served (a bad address, a port in use)."""


def parse_view_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` or ``PORT`` (on 127.0.0.1); port 0 takes a free one."""
    host, sep, port_text = text.rpartition(":")
    host = host.strip("[]") if sep else "127.0.0.1"
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"--view wants HOST:PORT or PORT, got {text!r}") from None
    if not 0 <= port <= 65535 or not host:
        raise ValueError(f"--view wants HOST:PORT with a port in 0..65535, got {text!r}")
    return host, port


class LiveServer:
    """Serves ``state`` on ``host:port`` from daemon threads until :meth:`close`."""

    def __init__(self, state: LiveState, host: str = "127.0.0.1", port: int = 8765) -> None:
        page = resources.files("companion.live").joinpath("page.html").read_bytes()
        handler = type("Handler", (_Handler,), {"state": state, "page": page})
        try:
            self._httpd = ThreadingHTTPServer((host, port), handler)
        except OSError as exc:
            raise LiveViewError(f"cannot serve the live view on {host}:{port}: "
                                f"{exc.strerror or exc}") from None
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="live-server",
                                        daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}/"

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    def __enter__(self) -> LiveServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Handler(BaseHTTPRequestHandler):
    state: LiveState
    page: bytes
    protocol_version = "HTTP/1.1"  # keep-alive: the page polls without a new connection each time

    def do_GET(self) -> None:
        url = urlparse(self.path)
        if url.path in ("/", "/index.html"):
            self._send(HTTPStatus.OK, "text/html; charset=utf-8", self.page)
        elif url.path == "/api/state":
            query = parse_qs(url.query)
            since, version = (_int(query.get(name, ["-1"])[0]) for name in ("since", "version"))
            body = json.dumps(self.state.snapshot(since, version, LONG_POLL_S)).encode()
            self._send(HTTPStatus.OK, "application/json", body)
        elif url.path == "/frame.jpg":
            seq, jpeg = self.state.frame()
            if jpeg is None:
                self._send(HTTPStatus.NOT_FOUND, "text/plain", b"no frame yet\n")
            else:
                self._send(HTTPStatus.OK, "image/jpeg", jpeg, {"X-Frame-Seq": str(seq)})
        else:
            self._send(HTTPStatus.NOT_FOUND, "text/plain", b"not found\n")

    def _send(self, status: HTTPStatus, content_type: str, body: bytes,
              headers: dict[str, str] | None = None) -> None:
        try:
            self.send_response(status)
            self.send_header("Content-Type", content_type)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            for name, value in (headers or {}).items():
                self.send_header(name, value)
            self.end_headers()
            self.wfile.write(body)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the browser went away mid-answer

    def log_message(self, format: str, *args: object) -> None:
        log.debug("live view: " + format, *args)


def _int(text: str) -> int:
    try:
        return max(-1, int(text))
    except ValueError:
        return -1
