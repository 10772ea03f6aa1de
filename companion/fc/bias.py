"""How far the autopilot's velocity estimate is off from the motion its own position shows.

PX4 v1.16 SITL (SIH) flies its velocity setpoints on a velocity estimate that is off by
0.1-0.6 m/s for seconds at a time (0.22 m/s rms, correlation about 7 s), while its position
estimate, anchored by GNSS, follows the truth within 0.1-0.3 m (docs/fidelity.md). Told to hold
zero velocity it then really moves at that error. The position estimate shows the real motion,
so the error is about ``v_estimate - d(p_estimate)/dt``; the client adds that to every velocity
setpoint it streams, so the vehicle moves as the DUT asked. An autopilot whose estimate is
consistent (ArduPilot SITL, the built-in vehicle by default) reads about zero here, and nothing
changes. The estimate is low-passed and bounded: a GNSS jump nudges it, never flings it.

The position estimate wanders too (on PX4 SIH at H_L 0.12-0.23 m rms), so where the companion
measures the true motion itself, from the downward camera (companion/ground_flow.py), that
measurement takes the horizontal place of the position's: :meth:`update_ground_velocity`. The
last one stands for ``GROUND_HOLD_S`` after the camera stops seeing the ground (the blind last
metre after `l:`), then the position estimate takes over again.

What the correction must undo depends on what the autopilot flies a velocity setpoint on. PX4's
offboard velocity control closes on the velocity estimate, so its error is the correction.
ArduCopter's GUIDED velocity moves a position target that its position loop follows on the
position estimate, so only that estimate's rate moves the vehicle; real ArduCopter SITL's
velocity estimate is off its own position's rate by about 0.02 m/s at every height (-0.016 N,
+0.014 E; docs/real_autopilots.md), and adding that to its setpoints cancelled the DUT's last
centimetres of command: it handed over 2-3 cm off, always to the same side. For such an
autopilot (``flown_on_position``) the correction is the velocity estimate's error less that
inconsistency, which is the position estimate's own error of rate.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from companion.fc.telemetry import Telemetry
from sitl.pose import clamp_abs

TIME_CONSTANT_S = 0.5   # low-pass of the error from the position estimate (its wander)
# The camera's measurements are sharp, and how closely to follow them depends on the autopilot:
# PX4 SIH's error swings by up to 0.8 m/s in two seconds, and PX4 makes a correction 0.4-0.55 s
# late on top, so there the observer's own lag is what the correction loses; ArduCopter's
# estimate is consistent, and following the camera closely only passes its noise on (a vehicle
# that makes all of a correction jiggles by it). So the gain is a Kalman filter's for an error
# that wanders: 1 - noise^2 / (mean square of the innovations), between these time constants.
# Real PX4 SIH, 20 trials: 0.5 s -> 0.1 s took the mean time from 32.8 to 25.7 s; real
# ArduCopter at 0.1 s: 15.4 -> 18.6 s over 15 paired trials (docs/real_autopilots.md).
GROUND_TIME_CONSTANTS_S = (0.1, 0.5)   # the error moving .. only noise
GROUND_NOISE_M_S = 0.05  # the camera's velocity error (within 0.01-0.04 m/s below 3 m)
GROUND_SPREAD_S = 2.0    # the innovations' mean square is taken over about this long
LIMIT_M_S = 1.0         # at most this much correction per axis (PX4 SIH: up to 0.6 seen)
_MAX_GAP_S = 0.5        # position samples further apart than this restart the estimate
GROUND_HOLD_S = 3.0     # a camera measurement stands this long over the position estimate's
_ESTIMATES_KEPT = 200   # velocity estimates kept to average over a camera measurement's span


@dataclass(frozen=True, slots=True)
class GroundVelocity:
    """The vehicle's true mean horizontal velocity (NED, m/s) from ``from_s`` to ``to_s``
    (clock times), as the companion's camera measured it; ``height_m``: of the centre of mass
    above the ground meanwhile; ``quality``: 0 (none) to 1 (a sharp match)."""

    from_s: float
    to_s: float
    north_m_s: float
    east_m_s: float
    height_m: float = math.nan
    quality: float = 1.0


class VelocityBiasObserver:
    """Feed :meth:`update` every poll; :meth:`body` is the correction to add to a body-frame
    (forward, right, down) velocity setpoint."""

    def __init__(self, time_constant_s: float = TIME_CONSTANT_S,
                 limit_m_s: float = LIMIT_M_S,
                 ground_time_constants_s: tuple[float, float] = GROUND_TIME_CONSTANTS_S) -> None:
        fast, slow = ground_time_constants_s
        if not (time_constant_s > 0 and 0 < fast <= slow and limit_m_s >= 0):
            raise ValueError("the time constants must be > 0 (the camera's fast one first) "
                             "and limit_m_s >= 0")
        self._tau = time_constant_s
        self._ground_taus = (fast, slow)
        self._limit = limit_m_s
        #: the autopilot flies velocity setpoints on its position estimate (ArduCopter's
        #: GUIDED), not on its velocity estimate (PX4's offboard); set once it is known
        self.flown_on_position = False
        self.reset()

    def reset(self) -> None:
        #: the velocity estimate's error (estimate minus truth), NED m/s
        self.bias_ned = (0.0, 0.0, 0.0)
        #: the velocity estimate less its position estimate's rate, low-passed
        self._inconsistency_ned = (0.0, 0.0, 0.0)
        self._last: tuple[float, tuple[float, float, float], tuple[float, float, float]] | None \
            = None
        self._estimates: deque[tuple[float, float, float]] = deque(maxlen=_ESTIMATES_KEPT)
        self._ground_until_s = -math.inf
        self._last_ground_to_s = -math.inf
        self._innovation_square = GROUND_NOISE_M_S ** 2  # (m/s)^2: mean of the axes' squares

    def update(self, telemetry: Telemetry) -> None:
        """Take the newest position sample, if there is one since the last call."""
        t, pose, velocity = telemetry.position_time_s, telemetry.pose, telemetry.velocity_ned_m_s
        if t is None or pose is None or velocity is None:
            return
        if self._last is not None and t <= self._last[0]:
            return  # no new sample since the last call
        position = (pose.north_m, pose.east_m, pose.down_m)
        last, self._last = self._last, (t, position, velocity)
        self._estimates.append((t, velocity[0], velocity[1]))
        if last is None:
            return
        dt = t - last[0]
        if dt > _MAX_GAP_S:
            return
        gain = dt / (self._tau + dt)
        # the mean velocity estimate over the interval against the displacement it saw
        inconsistency = tuple((v + v0) / 2.0 - (p - p0) / dt
                              for v, v0, p, p0 in zip(velocity, last[2], position, last[1]))
        bias = self._low_pass(self.bias_ned, inconsistency, gain)
        if t < self._ground_until_s:  # the camera's measurement holds the horizontal part
            bias = (self.bias_ned[0], self.bias_ned[1], bias[2])
        self.bias_ned = bias
        self._inconsistency_ned = self._low_pass(self._inconsistency_ned, inconsistency, gain)

    def _low_pass(self, state: tuple[float, float, float], target: tuple[float, ...],
                  gain: float) -> tuple[float, float, float]:
        """``state`` a ``gain`` of the way to ``target``, each axis bounded by the limit."""
        north, east, down = (clamp_abs(s + gain * (x - s), self._limit)
                             for s, x in zip(state, target))
        return north, east, down

    def update_ground_velocity(self, measured: GroundVelocity) -> None:
        """The true motion, measured by the camera: the velocity estimates received over its
        span against it, in place of the position estimate's motion (horizontally)."""
        inside = [(vn, ve) for t, vn, ve in self._estimates
                  if measured.from_s <= t <= measured.to_s]
        span = measured.to_s - measured.from_s
        if not inside or not span > 0:
            return
        mean_north = sum(v[0] for v in inside) / len(inside)
        mean_east = sum(v[1] for v in inside) / len(inside)
        bn, be, bd = self.bias_ned
        north, east = mean_north - measured.north_m_s - bn, mean_east - measured.east_m_s - be
        # what is new since the last measurement: spans that overlap share their frames
        step = min(span, max(measured.to_s - self._last_ground_to_s, 0.0))
        self._last_ground_to_s = measured.to_s
        if not step > 0:
            return
        self._innovation_square += step / (GROUND_SPREAD_S + step) * (
            (north * north + east * east) / 2.0 - self._innovation_square)
        fast, slow = (step / (tau + step) for tau in self._ground_taus)
        gain = min(max(1.0 - GROUND_NOISE_M_S ** 2 / self._innovation_square, slow), fast)
        self.bias_ned = (clamp_abs(bn + gain * north, self._limit),
                         clamp_abs(be + gain * east, self._limit), bd)
        self._ground_until_s = measured.to_s + GROUND_HOLD_S

    def correction_ned(self) -> tuple[float, float, float]:
        """What to add to a NED velocity setpoint: the error of the estimate the autopilot
        flies it on."""
        if not self.flown_on_position:
            return self.bias_ned
        (bn, be, bd), (cn, ce, cd) = self.bias_ned, self._inconsistency_ned
        return bn - cn, be - ce, bd - cd

    def body(self, yaw_rad: float) -> tuple[float, float, float]:
        """The correction in the body frame (forward, right, down) at heading ``yaw_rad``."""
        bn, be, bd = self.correction_ned()
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        return bn * c + be * s, -bn * s + be * c, bd
