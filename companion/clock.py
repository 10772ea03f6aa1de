"""The two clocks a landing runs on.

Companion code never calls ``time.sleep`` or ``time.monotonic`` for flight logic; it asks a
:class:`Clock`. With real hardware or an external SITL the clock is the wall clock. With the
built-in vehicle in lockstep, ``sleep`` advances the simulation instead (the vehicle steps its
physics and services its MAVLink endpoint), so the same waits and loops run deterministically and
faster than real time. Latency figures are always taken on the wall clock, separately.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable


class Clock(ABC):
    @abstractmethod
    def now(self) -> float:
        """Seconds on this clock (monotonic; the origin is arbitrary)."""

    @abstractmethod
    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` pass on this clock."""


class WallClock(Clock):
    """Real time, optionally scaled for a simulator that runs at a speed factor."""

    def __init__(self, speed_factor: float = 1.0) -> None:
        if speed_factor <= 0:
            raise ValueError(f"speed_factor must be > 0, got {speed_factor}")
        self._speed = speed_factor
        self._origin = time.monotonic()

    def now(self) -> float:
        return (time.monotonic() - self._origin) * self._speed

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds / self._speed)


class LockstepClock(Clock):
    """Simulated time advanced by a step function, in ticks of ``tick_s``.

    ``advance(dt)`` is the simulation's own step (for the built-in vehicle: physics plus its
    MAVLink endpoint's inbound and outbound traffic for that interval). A sleep shorter than a
    tick still advances one tick, so a polling loop always makes progress.
    """

    def __init__(self, advance: Callable[[float], None], tick_s: float = 0.01) -> None:
        if tick_s <= 0:
            raise ValueError(f"tick_s must be > 0, got {tick_s}")
        self._advance = advance
        self._tick = tick_s
        self._t = 0.0
        self._ticks = 0
        self._pace: float | None = None
        self._paced_from = (0.0, 0.0)  # (simulated, wall) time when pacing began

    def pace(self, factor: float) -> None:
        """From now on, let simulated time run at most ``factor`` times the wall clock (a landing
        someone watches: the live view). The ticks, and so the flight, stay the same."""
        if not factor > 0:
            raise ValueError(f"pace must be > 0, got {factor}")
        self._pace, self._paced_from = factor, (self._t, time.monotonic())

    def now(self) -> float:
        return self._t

    def sleep(self, seconds: float) -> None:
        steps = max(1, round(seconds / self._tick))
        for _ in range(steps):
            self._advance(self._tick)
            self._ticks += 1
            self._t = self._ticks * self._tick
        if self._pace is not None:
            sim0, wall0 = self._paced_from
            ahead_s = wall0 + (self._t - sim0) / self._pace - time.monotonic()
            if ahead_s > 0:
                time.sleep(ahead_s)


class Ticker:
    """Wakes a loop once every ``period_s`` on ``clock``, however long each cycle's work took.

    A camera's frames come on its own clock. Sleeping a whole period after each cycle's work
    stretches every cycle by that work: in real time against PX4 SITL, 15.7-18.9 frames a
    second instead of 25. A cycle that overran wakes the next at once, and the ticks it missed are
    dropped, not caught up in a burst. In lockstep, where work takes no simulated time, it
    sleeps exactly a period, as before.
    """

    def __init__(self, clock: Clock, period_s: float) -> None:
        if not period_s > 0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self._clock = clock
        self._period = period_s
        self._next = clock.now()

    def wait(self) -> None:
        """Sleep until the next tick (at once if it has passed)."""
        self._next = max(self._next + self._period, self._clock.now())
        self._clock.sleep(self._next - self._clock.now())
