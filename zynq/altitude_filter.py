"""A robust altitude estimate from rangefinder readings, so one bad reading cannot trip H_L.

The paper's controller compared each raw altitude with H_L, so a single noisy reading started the
autopilot's land too early. Here every reading passes four steps:

1. range check: readings outside ``[min_valid_m, max_valid_m]`` or not finite are dropped (PX4
   reads 0 before takeoff and 655.xx m when wrapped or out of range);
2. median of the last three valid readings, each carried to now at the estimated vertical speed,
   which removes any single spike whatever its size; carried, because the median of a descent's
   raw readings is the middle one, a reading old: at 25 Hz and 0.4 m/s the camera height came out
   1.6 cm high, and with the camera 0.5 m ahead of the centre of mass that showed the pad 0.5-1 cm
   less far ahead than it was below 3 m, so every rig arrived at H_L behind it (docs/controller.md);
3. innovation gate against the prediction: a reading farther than
   ``gate_m + gate_speed_m_s * age`` from where the vehicle can be is rejected, but
   ``step_confirm`` consecutive rejected readings that agree with each other are a real step
   (flying over a box, a wrong first reading) and re-initialise the filter;
4. an alpha-beta filter (altitude and vertical speed) that coasts through dropouts for at most
   ``max_coast_s``, after which the altitude is unknown (``None``).

The estimate says whether this update took a fresh reading (``measured``): the controller trips
H_L only on a measured estimate, never on a coasted prediction, so a dropout cannot land it.
"""

from __future__ import annotations

import logging
import math
import statistics
from collections import deque
from dataclasses import dataclass

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class AltitudeFilterConfig:
    """Parameters of :class:`AltitudeFilter`; the defaults suit a 10-60 Hz rangefinder."""

    min_valid_m: float = 0.1        # below: no echo / on the ground (PX4 reads 0 before takeoff)
    max_valid_m: float = 50.0       # above: wrapped or out of range (PX4 may read 655.35 m)
    gate_m: float = 0.5             # accepted distance from the prediction, plus ...
    gate_speed_m_s: float = 3.0     # ... how far the vehicle can move per second since the last fix
    step_confirm: int = 3           # agreeing rejected readings that make a real step
    alpha: float = 0.5              # altitude correction gain per reading (0, 1]
    beta: float = 0.1               # vertical-speed correction gain per reading [0, 1)
    max_coast_s: float = 1.0        # dropout longer than this: altitude unknown

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_valid_m < self.max_valid_m:
            raise ValueError(
                f"need 0 <= min_valid_m < max_valid_m, got {self.min_valid_m}, {self.max_valid_m}")
        if self.gate_m <= 0 or self.gate_speed_m_s < 0:
            raise ValueError(f"gate_m must be > 0 and gate_speed_m_s >= 0, got "
                             f"{self.gate_m}, {self.gate_speed_m_s}")
        if self.step_confirm < 1:
            raise ValueError(f"step_confirm must be >= 1, got {self.step_confirm}")
        if not (0.0 < self.alpha <= 1.0 and 0.0 <= self.beta < 1.0):
            raise ValueError(f"need 0 < alpha <= 1 and 0 <= beta < 1, got {self.alpha}, "
                             f"{self.beta}")
        if self.max_coast_s < 0:
            raise ValueError(f"max_coast_s must be >= 0, got {self.max_coast_s}")


@dataclass(frozen=True)
class AltitudeEstimate:
    altitude_m: float
    climb_rate_m_s: float   # positive = going up
    measured: bool          # this update accepted a fresh reading (False: coasting)


class AltitudeFilter:
    """Feed it every reading (None: none or a dropout) with the DUT's time; it reads no clock."""

    def __init__(self, config: AltitudeFilterConfig = AltitudeFilterConfig()) -> None:
        self._config = config
        self.reset()

    def reset(self) -> None:
        self._altitude: float | None = None
        self._rate = 0.0
        self._t_fix = 0.0                  # time of the last accepted reading
        self._t_state = 0.0                # time the state refers to
        self._recent: deque[tuple[float, float]] = deque(maxlen=3)  # (time, reading)
        self._rejected: deque[float] = deque(maxlen=self._config.step_confirm)
        self.rejected_count = 0            # readings dropped or gated out since reset, for logs

    def update(self, reading_m: float | None, t_s: float) -> AltitudeEstimate | None:
        """The estimate at ``t_s`` after ``reading_m``; None while the altitude is unknown."""
        cfg = self._config
        valid = (reading_m is not None and math.isfinite(reading_m)
                 and cfg.min_valid_m <= reading_m <= cfg.max_valid_m)
        if reading_m is not None and not valid:
            self.rejected_count += 1
            logger.debug("altitude reading %r out of range, dropped", reading_m)
        if valid:
            self._recent.append((t_s, float(reading_m)))
            if self._take(statistics.median(z + self._rate * (t_s - t) for t, z in self._recent),
                          t_s):
                return AltitudeEstimate(self._altitude, self._rate, True)
        return self._coast(t_s)

    def _take(self, z: float, t_s: float) -> bool:
        cfg = self._config
        if self._altitude is None:
            self._init(z, t_s)
            return True
        dt = max(0.0, t_s - self._t_state)
        predicted = self._altitude + self._rate * dt
        innovation = z - predicted
        gate = cfg.gate_m + cfg.gate_speed_m_s * max(0.0, t_s - self._t_fix)
        if abs(innovation) > gate:
            self.rejected_count += 1
            self._rejected.append(z)
            if (len(self._rejected) >= cfg.step_confirm
                    and max(self._rejected) - min(self._rejected) <= cfg.gate_m):
                logger.info("altitude step to %.2f m confirmed by %d readings", z,
                            len(self._rejected))
                self._init(statistics.median(self._rejected), t_s)
                return True
            logger.debug("altitude reading %.2f m gated out (predicted %.2f m)", z, predicted)
            return False
        self._rejected.clear()
        self._altitude = predicted + cfg.alpha * innovation
        if dt > 0:
            self._rate += cfg.beta * innovation / dt
        self._t_state = self._t_fix = t_s
        return True

    def _init(self, z: float, t_s: float) -> None:
        self._altitude, self._rate = z, 0.0
        self._t_state = self._t_fix = t_s
        self._rejected.clear()
        self._recent.clear()
        self._recent.append((t_s, z))

    def _coast(self, t_s: float) -> AltitudeEstimate | None:
        if self._altitude is None:
            return None
        if t_s - self._t_fix > self._config.max_coast_s:
            return None
        dt = max(0.0, t_s - self._t_state)
        return AltitudeEstimate(self._altitude + self._rate * dt, self._rate, False)
