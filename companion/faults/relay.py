"""The `mavlink-loss` fault: a UDP relay on the real MAVLink link that loses and delays packets.

The companion's flight-controller client and the autopilot keep speaking MAVLink over UDP as
always; the relay sits between them, so it works for any autopilot that speaks UDP (the
built-in vehicle, PX4 SITL) without either side knowing:

    autopilot --udp--> [autopilot side | relay | companion side] --udp--> companion

Each datagram, in each direction, is lost with probability ``loss_p`` or passed on after a
uniform 0-``jitter_s`` delay (datagrams may overtake each other, as on a radio link). Times
are the rig's clock: in lockstep :meth:`pump` runs with every simulation step, so a fault
campaign repeats; in real time a thread pumps it.
"""

from __future__ import annotations

import heapq
import itertools
import socket
import threading
from collections.abc import Callable

import numpy as np

from companion.faults.injectors import FaultCounts

_MAX_DATAGRAM = 65535


class LossyRelay:
    """Forwards between an autopilot and the companion's client at ``companion_port`` (on
    loopback). The autopilot sends to :attr:`autopilot_port`; the relay answers it at the
    address it last heard it from."""

    def __init__(self, companion_port: int, rng: np.random.Generator, counts: FaultCounts,
                 now: Callable[[], float], loss_p: float = 0.1, jitter_s: float = 0.05,
                 autopilot_port: int = 0) -> None:
        self._rng, self._counts, self._now = rng, counts, now
        self._loss_p, self._jitter_s = loss_p, jitter_s
        self._companion = ("127.0.0.1", companion_port)
        self._autopilot_side = self._socket(autopilot_port)
        self._companion_side = self._socket(0)
        self.autopilot_port = self._autopilot_side.getsockname()[1]
        self._autopilot: tuple[str, int] | None = None
        self._queue: list[tuple[float, int, socket.socket, bytes, tuple[str, int]]] = []
        self._order = itertools.count()  # ties in release time keep arrival order
        self._lock = threading.Lock()

    @staticmethod
    def _socket(port: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            sock.close()
            raise
        sock.setblocking(False)
        return sock

    def pump(self) -> None:
        """Take what arrived on both sides, send what is due."""
        with self._lock:
            now = self._now()
            for data, sender in self._receive(self._autopilot_side):
                self._autopilot = sender
                self._enqueue(now, self._companion_side, data, self._companion)
            for data, _ in self._receive(self._companion_side):
                if self._autopilot is not None:
                    self._enqueue(now, self._autopilot_side, data, self._autopilot)
            while self._queue and self._queue[0][0] <= now:
                _, _, sock, data, destination = heapq.heappop(self._queue)
                try:
                    sock.sendto(data, destination)
                except OSError:
                    pass  # the peer is gone or not up yet: the datagram is lost anyway

    def _receive(self, sock: socket.socket) -> list[tuple[bytes, tuple[str, int]]]:
        received = []
        while True:
            try:
                received.append(sock.recvfrom(_MAX_DATAGRAM))
            except (BlockingIOError, InterruptedError):
                return received
            except ConnectionRefusedError:
                continue

    def _enqueue(self, now: float, sock: socket.socket, data: bytes,
                 destination: tuple[str, int]) -> None:
        if self._rng.random() < self._loss_p:
            self._counts.mavlink_packets_lost += 1
            return
        self._counts.mavlink_packets_relayed += 1
        release = now + self._rng.uniform(0.0, self._jitter_s)
        heapq.heappush(self._queue, (release, next(self._order), sock, data, destination))

    def run_in_background(self, stop: threading.Event, period_s: float = 0.001) -> threading.Thread:
        """Pump every ``period_s`` of wall time until ``stop`` is set (real time)."""
        def loop() -> None:
            while not stop.wait(period_s):
                self.pump()

        thread = threading.Thread(target=loop, name="mavlink-loss-relay", daemon=True)
        thread.start()
        return thread

    def close(self) -> None:
        self._autopilot_side.close()
        self._companion_side.close()
