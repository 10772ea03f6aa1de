"""The offboard setpoint stream: the latest target resent at a steady rate, failing closed.

PX4 needs SET_POSITION_TARGET_LOCAL_NED at > 2 Hz before and during OFFBOARD; the DUT speaks
less regularly than that, so the stream fills the gaps. A velocity target that nobody renews
within ``timeout_s`` is not replayed: zero velocity and yaw rate go out instead, so a stalled
caller makes the vehicle stop, never fly on. Position targets are repeated as they are.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from companion.fc.base import TRACE
from companion.fc.telemetry import Telemetry
from sitl.pose import wrap_angle

logger = logging.getLogger(__name__)

_IGNORE_POSITION = (mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
                    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
                    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE)
_IGNORE_VELOCITY = (mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
                    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
                    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
_IGNORE_ACCEL = (mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
                 | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
                 | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
MASK_VELOCITY_YAW_RATE = _IGNORE_POSITION | _IGNORE_ACCEL | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
MASK_POSITION_YAW = (_IGNORE_VELOCITY | _IGNORE_ACCEL
                     | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
# A position with a velocity feed-forward: the estimate's velocity error (companion/fc/bias.py)
MASK_POSITION_VELOCITY_YAW = _IGNORE_ACCEL | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE


@dataclass(frozen=True, slots=True)
class VelocityTarget:
    """Body-frame (FRD, yaw-relative) velocity and clockwise yaw rate."""

    forward_m_s: float
    right_m_s: float
    down_m_s: float
    yaw_rate_rad_s: float
    given_s: float  # clock time the caller gave it

    @property
    def moving(self) -> bool:
        return any((self.forward_m_s, self.right_m_s, self.down_m_s, self.yaw_rate_rad_s))


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """A local NED position and absolute yaw."""

    north_m: float
    east_m: float
    down_m: float
    yaw_rad: float

    def errors(self, telemetry: Telemetry) -> tuple[float, float, float]:
        """(distance m, |yaw error| rad, speed m/s) of the vehicle from this target; inf
        while telemetry has no pose or velocity yet."""
        pose, velocity = telemetry.pose, telemetry.velocity_ned_m_s
        if pose is None or velocity is None:
            return math.inf, math.inf, math.inf
        distance = math.dist((pose.north_m, pose.east_m, pose.down_m),
                             (self.north_m, self.east_m, self.down_m))
        return (distance, abs(wrap_angle(self.yaw_rad - pose.yaw_rad)), math.hypot(*velocity))


class Arrival:
    """Whether the vehicle has arrived at ``target``: within the position and yaw tolerances
    without a break for ``settle_s``, or, where gusts keep it swinging (the `wind` fault: up to
    0.65 m and 0.08 rad about its hold on the PX4 SIH airframe), holding there on the whole:
    over ``gust_window_s`` its mean position within twice the tolerance, and every sample
    within ``gust_factor`` times the position and twice the yaw tolerance, once the vehicle has
    tried to settle for ``gust_after_s`` (so a calm arrival is judged as it always was). Not a
    speed
    threshold on the velocity estimate: a drifting estimator (PX4 SIH's is off by 0.2-0.5 m/s
    for seconds) may never read one while the position holds."""

    def __init__(self, target: PositionTarget, position_tolerance_m: float,
                 yaw_tolerance_rad: float, settle_s: float, gust_window_s: float = 4.0,
                 gust_factor: float = 3.0, gust_after_s: float = 12.0) -> None:
        self.target = target
        self._position_m = position_tolerance_m
        self._yaw_rad = yaw_tolerance_rad
        self._settle_s = settle_s
        self._gust_window_s = gust_window_s
        self._gust_m = gust_factor * position_tolerance_m
        self._gust_after_s = gust_after_s
        self._first_s: float | None = None
        self._inside_since: float | None = None
        self._recent: deque[tuple[float, tuple[float, float, float]]] = deque()

    def __call__(self, telemetry: Telemetry, now_s: float) -> bool:
        distance, yaw_error, _ = self.target.errors(telemetry)
        if not math.isfinite(distance):
            return False
        if self._first_s is None:
            self._first_s = now_s
        # both judged every time (not `or`): each keeps its own record of the recent past
        settled = self._settled(distance, yaw_error, now_s)
        held = self._held_on_mean(telemetry, distance, yaw_error, now_s)
        return settled or (held and now_s - self._first_s >= self._gust_after_s)

    def _settled(self, distance: float, yaw_error: float, now_s: float) -> bool:
        if distance > self._position_m or yaw_error > self._yaw_rad:
            self._inside_since = None
            return False
        if self._inside_since is None:
            self._inside_since = now_s
        return now_s - self._inside_since >= self._settle_s

    def _held_on_mean(self, telemetry: Telemetry, distance: float, yaw_error: float,
                      now_s: float) -> bool:
        pose, t = telemetry.pose, self.target
        recent = self._recent
        if distance > self._gust_m or yaw_error > 2.0 * self._yaw_rad:
            recent.clear()
            return False
        recent.append((now_s, (pose.north_m - t.north_m, pose.east_m - t.east_m,
                               pose.down_m - t.down_m)))
        while now_s - recent[0][0] > self._gust_window_s:
            recent.popleft()
        if now_s - recent[0][0] < 0.9 * self._gust_window_s:
            return False
        mean = [sum(offset[i] for _, offset in recent) / len(recent) for i in range(3)]
        return math.hypot(*mean) <= 2.0 * self._position_m


Target = VelocityTarget | PositionTarget


class SetpointStream:
    """``correction(body)`` is the autopilot's velocity-estimate error to add to what is sent
    (companion/fc/bias.py), in the body frame (``body`` True) or NED. Velocity
    targets carry it added, position targets as their velocity feed-forward, so the autopilot's
    position hold does not sit off by its estimate's error over its position gain."""

    def __init__(self, mav: mavlink.MAVLink, target: tuple[int, int], body_frame: int,
                 rate_hz: float, timeout_s: float,
                 correction: Callable[[bool], tuple[float, float, float]] = (
                     lambda body: (0.0, 0.0, 0.0))) -> None:
        self._mav = mav
        self._correction = correction
        self._system, self._component = target
        self._body_frame = body_frame
        self._period_s = 1.0 / rate_hz
        self._timeout_s = timeout_s
        self.target: Target | None = None
        self._last_sent_s = -math.inf
        self._stale_reported = False

    def set(self, target: Target | None, now_s: float) -> None:
        """Stream ``target`` from now on (sent at once); None stops the stream."""
        self.target = target
        self._stale_reported = False
        if target is not None:
            self._send(now_s)

    def service(self, now_s: float) -> None:
        """Resend the target if one is due."""
        if self.target is not None and now_s - self._last_sent_s >= self._period_s:
            self._send(now_s)

    def _send(self, now_s: float) -> None:
        target = self.target
        boot_ms = int(now_s * 1000) & 0xFFFFFFFF
        if isinstance(target, VelocityTarget):
            if target.moving and now_s - target.given_s > self._timeout_s:
                if not self._stale_reported:
                    logger.warning("no new velocity setpoint for %.2f s: streaming zero velocity",
                                   now_s - target.given_s)
                    self._stale_reported = True
                target = VelocityTarget(0.0, 0.0, 0.0, 0.0, target.given_s)
            cf, cr, cd = self._correction(True)
            self._mav.set_position_target_local_ned_send(
                boot_ms, self._system, self._component, self._body_frame,
                MASK_VELOCITY_YAW_RATE, 0.0, 0.0, 0.0, target.forward_m_s + cf,
                target.right_m_s + cr, target.down_m_s + cd, 0.0, 0.0, 0.0, 0.0,
                target.yaw_rate_rad_s)
        else:
            vn, ve, vd = self._correction(False)
            self._mav.set_position_target_local_ned_send(
                boot_ms, self._system, self._component, mavlink.MAV_FRAME_LOCAL_NED,
                MASK_POSITION_VELOCITY_YAW, target.north_m, target.east_m, target.down_m,
                vn, ve, vd, 0.0, 0.0, 0.0, target.yaw_rad, 0.0)
        logger.log(TRACE, "sent setpoint %s", target)
        self._last_sent_s = now_s
