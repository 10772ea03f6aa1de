"""A MAVLink telemetry log (``.tlog``): each packet after its time, as pymavlink, MAVExplorer and
QGroundControl read it: an 8-byte big-endian count of microseconds since the Unix epoch, then
the packet's bytes, both directions in one file."""

from __future__ import annotations

import struct
import threading
from typing import BinaryIO

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends packets to ``stream``; ``epoch_s`` is the Unix time of the clock's zero, so a
    lockstep run's log reads in simulated time. Thread-safe (the MAVSDK backend's reader thread
    and the caller may both write), flushed per packet."""

    def __init__(self, stream: BinaryIO, epoch_s: float) -> None:
        self._stream = stream
        self._epoch_s = epoch_s
        self._lock = threading.Lock()
        self.packets = 0

    def write(self, t_s: float, packet: bytes) -> None:
        stamp = _STAMP.pack(max(int(round((self._epoch_s + t_s) * 1e6)), 0))
        with self._lock:
            if self._stream.closed:
                return
            self._stream.write(stamp + packet)
            self._stream.flush()
            self.packets += 1

    def close(self) -> None:
        with self._lock:
            self._stream.close()
