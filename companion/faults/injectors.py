"""The injectors behind the fault profiles (profiles.py), each on its own, each counting what
it did. Times are the rig's clock (simulated seconds in lockstep), so a fault happens at the
same moment of a trial whatever the machine's speed.
"""

from __future__ import annotations

import math
import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Generic, TypeVar

import numpy as np

from companion.dut_link import ByteLink
from sitl.pose import Pose

T = TypeVar("T")


@dataclass(slots=True)
class FaultCounts:
    """What the faults of one trial actually did (trials.csv columns, summary totals)."""

    serial_bytes_corrupted: int = 0
    serial_bursts: int = 0
    serial_lines_delayed: int = 0
    frames_dropped: int = 0
    frames_delayed: int = 0
    range_outliers: int = 0
    range_invalid: int = 0
    range_dropout_readings: int = 0
    mavlink_packets_lost: int = 0
    mavlink_packets_relayed: int = 0
    dut_resets: int = 0
    companion_crashes: int = 0

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


COUNT_NAMES = tuple(f.name for f in fields(FaultCounts))


class NoisyLink:
    """A byte link whose bytes are corrupted, both ways: each byte replaced by another with
    probability ``byte_p``, and a burst of ``burst_bytes`` random bytes about every
    ``burst_every_s`` (exponential gaps) slipped into whichever direction is used next.

    What happens to a chunk is drawn from the trial's ``seed``, the direction, the clock and the
    chunk itself, not from one running stream: the link's own recovery waits on the wall clock
    (a loaded machine may resend once more), and an extra chunk must not shift what every
    later one suffers, or a campaign would not repeat its rows."""

    def __init__(self, link: ByteLink, seed: tuple[int, ...], now: Callable[[], float],
                 counts: FaultCounts, byte_p: float = 1e-3, burst_every_s: float = 10.0,
                 burst_bytes: tuple[int, int] = (5, 20)) -> None:
        self._link, self._seed, self._now, self._counts = link, seed, now, counts
        self._byte_p, self._burst_every_s, self._burst_bytes = byte_p, burst_every_s, burst_bytes
        self._bursts = np.random.default_rng([*seed, 0])
        self._next_burst_s = now() + self._bursts.exponential(burst_every_s)
        self._seen: dict[tuple[int, int, int], int] = {}  # chunks this instant, for repeats
        self._instant_ms: int | None = None

    def write(self, data: bytes) -> None:
        self._link.write(self._corrupt(data, toward_dut=True))

    def read(self, timeout: float) -> bytes:
        return self._corrupt(self._link.read(timeout), toward_dut=False)

    def close(self) -> None:
        self._link.close()

    def _chunk_rng(self, data: bytes, toward_dut: bool, now: float) -> np.random.Generator:
        instant = int(round(now * 1000.0))
        if instant != self._instant_ms:
            self._instant_ms, self._seen = instant, {}
        key = (int(toward_dut), instant, zlib.crc32(data))
        repeat = self._seen.get(key, 0)
        self._seen[key] = repeat + 1
        return np.random.default_rng([*self._seed, 1, *key, repeat])

    def _corrupt(self, data: bytes, toward_dut: bool) -> bytes:
        now = self._now()
        corrupted = data
        if data:
            rng = self._chunk_rng(data, toward_dut, now)
            out = np.frombuffer(data, dtype=np.uint8).copy()
            hit = np.flatnonzero(rng.random(out.size) < self._byte_p)
            # adding 1-255 (mod 256) always changes the byte
            out[hit] = (out[hit] + rng.integers(1, 256, hit.size)) % 256
            self._counts.serial_bytes_corrupted += int(hit.size)
            corrupted = out.tobytes()
        if now >= self._next_burst_s:
            self._next_burst_s = now + self._bursts.exponential(self._burst_every_s)
            size = int(self._bursts.integers(self._burst_bytes[0], self._burst_bytes[1] + 1))
            burst = self._bursts.integers(0, 256, size, dtype=np.uint8).tobytes()
            self._counts.serial_bursts += 1
            self._counts.serial_bytes_corrupted += size
            at = int(self._bursts.integers(0, len(corrupted) + 1))
            corrupted = corrupted[:at] + burst + corrupted[at:]
        return corrupted


class DelayLine(Generic[T]):
    """Values come out in the order they went in, each at least a random ``low_s``-``high_s``
    after it went in (a later one never overtakes: a serial line keeps its order)."""

    def __init__(self, rng: np.random.Generator, low_s: float, high_s: float,
                 counts: FaultCounts) -> None:
        self._rng, self._low_s, self._high_s, self._counts = rng, low_s, high_s, counts
        self._queue: deque[tuple[float, T]] = deque()
        self._last_release_s = -math.inf

    def put(self, value: T, now: float) -> None:
        release = max(self._last_release_s, now + self._rng.uniform(self._low_s, self._high_s))
        self._last_release_s = release
        self._queue.append((release, value))
        self._counts.serial_lines_delayed += 1

    def take(self, now: float) -> list[T]:
        """Everything due by ``now``, oldest first."""
        due = []
        while self._queue and self._queue[0][0] <= now:
            due.append(self._queue.popleft()[1])
        return due


class FrameDrops:
    """Frames that never reach the DUT: bursts of 1-``max_burst`` frames with at least one
    frame between them, started at a rate that loses ``fraction`` of all frames in the long
    run (delivered stretches of mean 1/p frames against bursts of mean (1 + max_burst) / 2)."""

    def __init__(self, rng: np.random.Generator, counts: FaultCounts, fraction: float = 0.1,
                 max_burst: int = 5) -> None:
        self._rng, self._counts, self._max_burst = rng, counts, max_burst
        mean_burst = (1 + max_burst) / 2
        self._start_p = fraction / (mean_burst * (1.0 - fraction))
        self._left = 0
        self._after_burst = False

    def drop(self) -> bool:
        if self._left == 0:
            if self._after_burst or self._rng.random() >= self._start_p:
                self._after_burst = False
                return False
            self._left = int(self._rng.integers(1, self._max_burst + 1))
        self._left -= 1
        self._after_burst = self._left == 0
        self._counts.frames_dropped += 1
        return True


class VideoDelay:
    """What the camera saw ``delay_s`` ago: the newest pose at least that old (the first one
    until the delay has passed)."""

    def __init__(self, counts: FaultCounts, delay_s: float = 0.1) -> None:
        self._counts, self.delay_s = counts, delay_s
        self._poses: deque[tuple[float, Pose]] = deque()

    def pose(self, pose: Pose, now: float) -> Pose:
        self._poses.append((now, pose))
        while len(self._poses) > 1 and self._poses[1][0] <= now - self.delay_s:
            self._poses.popleft()
        self._counts.frames_delayed += 1
        return self._poses[0][1]


class RangefinderFaults:
    """The altitude the DUT is given, broken: ``outlier_p`` readings uniform within the
    sensor's range, ``invalid_p`` invalid ones (0 m, as an autopilot reports no echo), and
    once, when the reading first falls below a random 1.5-4.5 m on the way down, ``dropout_s``
    of invalid readings."""

    INVALID_M = 0.0

    def __init__(self, rng: np.random.Generator, counts: FaultCounts, outlier_p: float = 0.05,
                 invalid_p: float = 0.02, dropout_s: float = 1.0,
                 range_m: tuple[float, float] = (0.1, 40.0)) -> None:
        self._rng, self._counts = rng, counts
        self._outlier_p, self._invalid_p, self._dropout_s = outlier_p, invalid_p, dropout_s
        self._range_m = range_m
        self._dropout_below_m = float(rng.uniform(1.5, 4.5))
        self._dropout_from_s: float | None = None

    def reading(self, value: float | None, now: float) -> float | None:
        """The reading to give instead of ``value`` (None: no reading this cycle)."""
        if value is not None and self._dropout_from_s is None and value < self._dropout_below_m:
            self._dropout_from_s = now
        if self._dropout_from_s is not None and now - self._dropout_from_s < self._dropout_s:
            self._counts.range_dropout_readings += 1
            return self.INVALID_M
        u = self._rng.random()
        if u < self._outlier_p:
            self._counts.range_outliers += 1
            return float(self._rng.uniform(*self._range_m))
        if u < self._outlier_p + self._invalid_p:
            self._counts.range_invalid += 1
            return self.INVALID_M
        return value
