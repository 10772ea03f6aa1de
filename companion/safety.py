"""Safety between the DUT's setpoints and the autopilot: clamps, a fail-closed watchdog, a geofence.

Every setpoint that reaches MAVLink has passed through here. The watchdog fails closed: when no valid
setpoint has arrived for ``watchdog_s`` it outputs zero velocity (never the last setpoint again, unlike
MAVSDK's automatic resend), and after ``watchdog_abort_s`` it asks the session to abort the landing
(hold, then land).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from sitl.pose import Pose


@dataclass(frozen=True, slots=True)
class SafetyConfig:
    max_horizontal_speed_m_s: float = 3.0
    max_vertical_speed_m_s: float = 1.5
    max_yaw_rate_deg_s: float = 60.0
    watchdog_s: float = 0.5          # no valid setpoint this long -> zero velocity
    watchdog_abort_s: float = 3.0    # ... this long -> abort: hold, then land
    geofence_radius_m: float = 15.0  # horizontal distance from the pad's centre
    geofence_max_altitude_m: float = 20.0
    timeout_s: float = 120.0         # trigger to touchdown

    def __post_init__(self) -> None:
        for name in ("max_horizontal_speed_m_s", "max_vertical_speed_m_s", "max_yaw_rate_deg_s",
                     "watchdog_s", "watchdog_abort_s", "geofence_radius_m",
                     "geofence_max_altitude_m", "timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        if self.watchdog_abort_s < self.watchdog_s:
            raise ValueError("watchdog_abort_s must not be shorter than watchdog_s")


@dataclass(frozen=True, slots=True)
class Setpoint:
    """Body-frame velocity (forward, right, down) and yaw rate, as the DUT's `v:`/`y:` carry them."""

    forward_m_s: float
    right_m_s: float
    down_m_s: float
    yaw_rate_deg_s: float


ZERO = Setpoint(0.0, 0.0, 0.0, 0.0)


def clamp(setpoint: Setpoint, config: SafetyConfig) -> Setpoint | None:
    """The setpoint within the limits (horizontal speed scaled, keeping its direction), or None
    when any component is not a finite number."""
    values = (setpoint.forward_m_s, setpoint.right_m_s, setpoint.down_m_s, setpoint.yaw_rate_deg_s)
    if not all(math.isfinite(v) for v in values):
        return None
    horizontal = math.hypot(setpoint.forward_m_s, setpoint.right_m_s)
    scale = min(1.0, config.max_horizontal_speed_m_s / horizontal) if horizontal > 0 else 1.0
    vz, yaw = config.max_vertical_speed_m_s, config.max_yaw_rate_deg_s
    return Setpoint(setpoint.forward_m_s * scale, setpoint.right_m_s * scale,
                    min(vz, max(-vz, setpoint.down_m_s)),
                    min(yaw, max(-yaw, setpoint.yaw_rate_deg_s)))


class WatchdogState(Enum):
    LIVE = "live"
    STALE = "stale"    # zero velocity is being sent
    ABORT = "abort"    # the session must stop the landing


class SetpointWatchdog:
    def __init__(self, config: SafetyConfig, start_s: float) -> None:
        self._config = config
        self._latest = ZERO
        self._latest_s = start_s
        self._stale = False
        self.trips = 0

    def accept(self, setpoint: Setpoint, t_s: float) -> None:
        self._latest, self._latest_s = setpoint, t_s
        self._stale = False

    def age_s(self, t_s: float) -> float:
        """How long ago the last valid setpoint came (or the watch began)."""
        return t_s - self._latest_s

    def output(self, t_s: float) -> tuple[Setpoint, WatchdogState]:
        age = self.age_s(t_s)
        if age <= self._config.watchdog_s:
            return self._latest, WatchdogState.LIVE
        if not self._stale:
            self._stale = True
            self.trips += 1
        state = WatchdogState.ABORT if age > self._config.watchdog_abort_s else WatchdogState.STALE
        return ZERO, state


def geofence_violation(pose: Pose, config: SafetyConfig, pad_north_m: float = 0.0,
                       pad_east_m: float = 0.0) -> str | None:
    """A one-line reason when the vehicle is outside the fence around the pad, else None."""
    distance = math.hypot(pose.north_m - pad_north_m, pose.east_m - pad_east_m)
    if distance > config.geofence_radius_m:
        return f"{distance:.1f} m from the pad (fence {config.geofence_radius_m:g} m)"
    if pose.altitude_m > config.geofence_max_altitude_m:
        return f"altitude {pose.altitude_m:.1f} m (fence {config.geofence_max_altitude_m:g} m)"
    return None
