"""The last metre after `l:`: hold the hand-over's place by the vehicle's true motion.

Below H_L the DUT no longer sees the pad, and the companion flies straight down (session.py).
A gust in that second carried the built-in vehicle 0.06 m rms per axis in the `wind` fault
(docs/faults.md). The hold sums the vehicle's velocity from the hand-over on, as the companion
knows it best: the autopilot's estimate less the error the camera measured in it
(``FlightController.true_velocity_ned``, companion/fc/bias.py; the camera keeps measuring down
to 0.3 m), and steers back by what it has summed. Not the autopilot's position estimate: PX4's
converges on the truth at up to 0.25 m/s, a motion that is not the vehicle's.

It also brakes the motion itself (``DAMPING``): on real PX4 the DUT handed over while the
vehicle still moved at up to 0.14 m/s sideways (a correction under way: 20 recorded landings,
docs/real_autopilots.md), and with PX4 making a command 0.3 s late and 63 % of it in 0.9 s, a
zero setpoint alone let it run on for most of the blind second, 0.1-0.2 m.
"""

from __future__ import annotations

import math

GAIN_PER_S = 2.5     # velocity back per metre gone (the PX4 personality makes 63 % of a step in
LIMIT_M_S = 0.5      # 0.9 s: a gain of 1 gave back less of a gust within the second)
DAMPING = 1.0        # velocity against the motion, per m/s of it
MAX_STEP_S = 0.2     # a longer gap between velocities is not integrated across


class BlindHold:
    """Feed :meth:`track` every poll; :meth:`velocity_body` is the way back."""

    def __init__(self, gain_per_s: float = GAIN_PER_S, limit_m_s: float = LIMIT_M_S,
                 damping: float = DAMPING) -> None:
        if not (gain_per_s >= 0 and limit_m_s >= 0 and damping >= 0):
            raise ValueError("gain_per_s, limit_m_s and damping must be >= 0")
        self._gain = gain_per_s
        self._limit = limit_m_s
        self._damping = damping
        self._last: tuple[float, tuple[float, float]] | None = None
        self.north_m = 0.0  # gone since the first velocity tracked
        self.east_m = 0.0

    def track(self, now_s: float, velocity_ne: tuple[float, float] | None) -> None:
        """The vehicle's horizontal velocity (north, east, m/s) at ``now_s``, or None."""
        if velocity_ne is None:
            return
        if self._last is not None:
            dt = now_s - self._last[0]
            if 0.0 < dt <= MAX_STEP_S:  # trapezoids
                self.north_m += 0.5 * (self._last[1][0] + velocity_ne[0]) * dt
                self.east_m += 0.5 * (self._last[1][1] + velocity_ne[1]) * dt
        self._last = (now_s, velocity_ne)

    def velocity_body(self, yaw_rad: float) -> tuple[float, float]:
        """(forward, right) back toward the hand-over's place and against the motion, bounded,
        at heading ``yaw_rad``."""
        moving_north, moving_east = (0.0, 0.0) if self._last is None else self._last[1]
        north = -self._gain * self.north_m - self._damping * moving_north
        east = -self._gain * self.east_m - self._damping * moving_east
        speed = math.hypot(north, east)
        if speed > self._limit:
            north, east = north * self._limit / speed, east * self._limit / speed
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        return north * c + east * s, -north * s + east * c
