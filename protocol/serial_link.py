"""Serial links: open a port by pyserial URL, move bytes, and make connected pty pairs.

Links move bytes only; framing lives in :mod:`protocol.encoding` and :mod:`protocol.decoding`.
``url`` is anything :func:`serial.serial_for_url` takes: a device path (``/dev/ttyUSB0``), a
pseudo-terminal path (see :class:`PtyPair`), ``loop://`` (bytes written come back, for tests) or
``socket://host:port`` (a TCP byte stream). Defaults are the reference settings, 57600 baud 8N1.
"""

from __future__ import annotations

import errno
import io
import logging
import os
import select
import threading
import tty
from collections.abc import Iterator
from contextlib import contextmanager
from types import TracebackType

import serial

from protocol.errors import HilLandingError

_log = logging.getLogger(__name__)

TRAFFIC = 5  # log level of per-chunk traffic, below DEBUG
DEFAULT_BAUDRATE = 57600
DEFAULT_TIMEOUT_S = 1.0

_BUSY = {errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY}


class LinkError(HilLandingError, OSError):
    """A serial link could not be opened, or failed while in use; ``url`` names the port."""

    def __init__(self, message: str, url: str) -> None:
        super().__init__(message)
        self.url = url


def _reason(exc: serial.SerialException) -> str:
    """One line saying why pyserial failed, without its nested tracebacks and repeats."""
    cause = exc if exc.errno is not None else exc.__context__
    code = getattr(cause, "errno", None)
    if code in _BUSY:
        return "port is busy (open in another program)"
    if code is not None:
        return os.strerror(code)
    return " ".join(str(exc).split())


def open_serial(
    url: str, baudrate: int = DEFAULT_BAUDRATE, timeout: float | None = DEFAULT_TIMEOUT_S
) -> serial.SerialBase:
    """Open ``url`` at ``baudrate``, 8N1, reads waiting at most ``timeout`` s (None: forever).

    The port is locked for exclusive use where the platform allows (device and pty paths), so a
    second opener gets "busy". A missing, busy or unusable port raises :class:`LinkError` with a
    one-line message; an unknown URL scheme or bad setting raises ValueError.
    """
    try:
        return serial.serial_for_url(
            url,
            baudrate=baudrate,
            bytesize=serial.EIGHTBITS,
            parity=serial.PARITY_NONE,
            stopbits=serial.STOPBITS_ONE,
            timeout=timeout,
            exclusive=True,
        )
    except serial.SerialException as exc:
        raise LinkError(f"cannot open serial port {url}: {_reason(exc)}", url) from exc
    except ValueError as exc:
        raise ValueError(f"cannot open serial port {url}: {exc}") from exc


class SerialLink:
    """Bytes to and from one open pyserial port. Errors in use become :class:`LinkError`."""

    def __init__(self, port: serial.SerialBase) -> None:
        self._port = port
        self.url: str = port.port or ""

    @classmethod
    def open(
        cls, url: str, baudrate: int = DEFAULT_BAUDRATE, timeout: float | None = DEFAULT_TIMEOUT_S
    ) -> SerialLink:
        """A link over :func:`open_serial` (same arguments and errors)."""
        return cls(open_serial(url, baudrate, timeout))

    @contextmanager
    def _failing(self, action: str) -> Iterator[None]:
        """Re-raise pyserial's errors during ``action`` as one-line :class:`LinkError`."""
        try:
            yield
        except serial.SerialException as exc:
            message = f"serial link {self.url}: {action} failed: {_reason(exc)}"
            raise LinkError(message, self.url) from exc

    def write(self, data: bytes) -> None:
        """Send all of ``data``."""
        with self._failing("write"):
            self._port.write(data)
            self._port.flush()
        if _log.isEnabledFor(TRAFFIC):
            _log.log(TRAFFIC, "%s sent %r", self.url, bytes(data))

    def read_available(self) -> bytes:
        """The bytes that have already arrived, without waiting (b"" if none)."""
        chunks = []
        with self._failing("read"):
            while waiting := self._port.in_waiting:
                chunks.append(self._port.read(waiting))
        data = b"".join(chunks)
        if data and _log.isEnabledFor(TRAFFIC):
            _log.log(TRAFFIC, "%s received %r", self.url, data)
        return data

    def read(self, timeout: float) -> bytes:
        """Wait up to ``timeout`` s for a first byte; returns all that arrived (b"" if none)."""
        with self._failing("read"):
            if self._port.timeout != timeout:
                self._port.timeout = timeout
            first = self._port.read(1)
        return first + self.read_available() if first else b""

    def fileno(self) -> int | None:
        """The port's descriptor, to wait in ``select``; None where the URL has none (loop://)."""
        with self._failing("fileno"):
            try:
                return self._port.fileno()
            except io.UnsupportedOperation:
                return None

    def close(self) -> None:
        self._port.close()

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


_RELAY_BUFFER_BYTES = 1 << 16  # per direction; beyond it the relay stops reading (back-pressure)


class PtyPair:
    """Two pseudo-terminals wired to each other, like ``socat pty pty``: a null-modem cable.

    Bytes written to ``pc_path`` come out of ``dut_path`` and the other way round. Each path is
    an ordinary terminal device that pyserial (:func:`open_serial`) opens from any process of
    this user. Both are raw (no echo, no line editing, no CR/LF translation). A relay thread
    copies between the two pty masters; this object keeps the slave ends open too, so a client
    may close and reopen its end. Use as a context manager, or call :meth:`close`.
    """

    def __init__(self) -> None:
        self._fds: list[int] = []
        try:
            masters, slaves = [], []
            for _ in range(2):
                master, slave = os.openpty()
                self._fds += [master, slave]
                masters.append(master)
                slaves.append(slave)
                tty.setraw(slave)
                os.set_blocking(master, False)
            self.pc_path: str = os.ttyname(slaves[0])
            self.dut_path: str = os.ttyname(slaves[1])
            self._wake_read, self._wake_write = os.pipe()
            self._fds += [self._wake_read, self._wake_write]
        except OSError as exc:
            self._close_fds()
            raise LinkError(f"cannot create a pseudo-terminal pair: {exc.strerror}", "pty") from exc
        self._masters = masters
        self._closed = False
        self._thread = threading.Thread(target=self._relay, name="pty-relay", daemon=True)
        self._thread.start()
        _log.debug("pty pair %s <-> %s", self.pc_path, self.dut_path)

    def _relay(self) -> None:
        first, second = self._masters
        peer = {first: second, second: first}
        # Bytes waiting to be written into each master (i.e. to come out of its slave).
        outgoing = {first: bytearray(), second: bytearray()}
        while True:
            readable = [self._wake_read] + [
                m for m in self._masters if len(outgoing[peer[m]]) < _RELAY_BUFFER_BYTES
            ]
            writable = [m for m in self._masters if outgoing[m]]
            ready_read, ready_write, _ = select.select(readable, writable, [])
            if self._wake_read in ready_read:
                return
            try:
                for master in ready_read:
                    try:
                        outgoing[peer[master]] += os.read(master, _RELAY_BUFFER_BYTES)
                    except BlockingIOError:
                        pass
                for master in ready_write:
                    try:
                        del outgoing[master][: os.write(master, outgoing[master])]
                    except BlockingIOError:
                        pass
            except OSError as exc:  # not expected while we hold the slaves open
                _log.error("pty relay %s <-> %s stopped: %s", self.pc_path, self.dut_path, exc)
                return

    def inject(self, to: str, data: bytes) -> None:
        """Put ``data`` on the line as if it arrived at ``to`` ("pc" or "dut"): line noise for
        fault tests. It may land between the bytes the relay forwards, as real noise does."""
        if to not in ("pc", "dut"):
            raise ValueError(f"inject to 'pc' or 'dut', got {to!r}")
        if self._closed:
            raise LinkError("the pty pair is closed", self.pc_path if to == "pc" else self.dut_path)
        os.write(self._masters[0 if to == "pc" else 1], data)

    def _close_fds(self) -> None:
        for fd in self._fds:
            os.close(fd)
        self._fds = []

    def close(self) -> None:
        """Stop the relay and close both pseudo-terminals (idempotent)."""
        if self._closed:
            return
        self._closed = True
        os.write(self._wake_write, b"x")
        self._thread.join()
        self._close_fds()
        _log.debug("pty pair %s <-> %s closed", self.pc_path, self.dut_path)

    def __enter__(self) -> PtyPair:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
