"""MAVSDK telemetry subscriptions folded into one :class:`~companion.fc.telemetry.Telemetry`.

Each subscription runs as a task on the backend's event loop and replaces the shared value
under a lock (callers read an immutable snapshot), stamping what changed with ``clock.now()``.
MAVSDK reports flight modes as its own ``FlightMode``; they are named here the way the
autopilot names them (PX4 ``AUTO.LOITER``, ArduCopter ``LOITER``), as the pymavlink backend does.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import math
import threading
from collections.abc import AsyncIterator, Callable
from typing import Any

from mavsdk.asyncio.plugins.telemetry import FlightMode, TelemetryAsync

from companion.clock import Clock
from companion.fc.base import TRACE
from companion.fc.ground_truth import ground_truth_from
from companion.fc.telemetry import LandedState, Telemetry, distance_reading_m, euler_from_quaternion
from sitl.pose import Pose

logger = logging.getLogger(__name__)

PX4_MODE_NAMES = {
    FlightMode.READY: "AUTO.READY", FlightMode.TAKEOFF: "AUTO.TAKEOFF",
    FlightMode.HOLD: "AUTO.LOITER", FlightMode.MISSION: "AUTO.MISSION",
    FlightMode.RETURN_TO_LAUNCH: "AUTO.RTL", FlightMode.LAND: "AUTO.LAND",
    FlightMode.OFFBOARD: "OFFBOARD", FlightMode.FOLLOW_ME: "AUTO.FOLLOW_TARGET",
    FlightMode.MANUAL: "MANUAL", FlightMode.ALTCTL: "ALTCTL", FlightMode.POSCTL: "POSCTL",
    FlightMode.ACRO: "ACRO", FlightMode.STABILIZED: "STABILIZED",
    FlightMode.RATTITUDE: "RATTITUDE",
}
# MAVSDK's ArduCopter translation (system_impl.cpp): GUIDED is its Offboard, LOITER its Hold.
COPTER_MODE_NAMES = {
    FlightMode.HOLD: "LOITER", FlightMode.MISSION: "AUTO", FlightMode.RETURN_TO_LAUNCH: "RTL",
    FlightMode.LAND: "LAND", FlightMode.OFFBOARD: "GUIDED", FlightMode.FOLLOW_ME: "FOLLOW",
    FlightMode.ALTCTL: "ALT_HOLD", FlightMode.POSCTL: "POSHOLD", FlightMode.ACRO: "ACRO",
    FlightMode.STABILIZED: "STABILIZE",
}
# MAVSDK's DistanceSensor orientation for MAV_SENSOR_ROTATION_PITCH_270 (looking down)
_DOWNWARD_PITCH_DEG = 270.0


def mode_name(autopilot: str, mode: FlightMode) -> str | None:
    """The autopilot's own name for MAVSDK's ``mode``; None for a mode MAVSDK cannot name."""
    names = PX4_MODE_NAMES if autopilot == "px4" else COPTER_MODE_NAMES
    return names.get(mode)


def _is_downward(orientation: Any) -> bool:
    pitch = getattr(orientation, "pitch_deg", math.nan)
    return math.isfinite(pitch) and abs(math.remainder(pitch - _DOWNWARD_PITCH_DEG, 360.0)) < 1.0


class TelemetryFeed:
    """The latest telemetry of one system, kept up to date by subscription tasks."""

    def __init__(self, clock: Clock, autopilot: str) -> None:
        self._clock = clock
        self._autopilot = autopilot
        self._lock = threading.Lock()
        self._telemetry = Telemetry()
        self._position: tuple[float, float, float] | None = None
        self._attitude: tuple[float, float, float] | None = None

    @property
    def telemetry(self) -> Telemetry:
        with self._lock:
            return self._telemetry

    def start(self, plugin: TelemetryAsync) -> list[asyncio.Task]:
        """Start one task per subscription (call on the event loop)."""
        subscriptions: list[tuple[str, Callable[[], AsyncIterator[Any]],
                                  Callable[[Any], dict]]] = [
            ("position_velocity_ned", plugin.subscribe_position_velocity_ned, self._local),
            ("attitude_quaternion", plugin.subscribe_attitude_quaternion, self._quaternion),
            ("distance_sensor", plugin.subscribe_distance_sensor, self._distance),
            ("landed_state", plugin.subscribe_landed_state, self._landed),
            ("armed", plugin.subscribe_armed, lambda armed: {"armed": bool(armed)}),
            ("flight_mode", plugin.subscribe_flight_mode, self._mode),
            ("position", plugin.subscribe_position, self._global),
            ("health", plugin.subscribe_health, lambda h: {"prearm_ok": bool(h.is_armable)}),
            ("status_text", plugin.subscribe_status_text, self._status_text),
        ]
        return [asyncio.get_running_loop().create_task(self._follow(name, subscribe, fold),
                                                       name=f"mavsdk-{name}")
                for name, subscribe, fold in subscriptions]

    async def _follow(self, name: str, subscribe: Callable[[], AsyncIterator[Any]],
                      fold: Callable[[Any], dict]) -> None:
        async for value in subscribe():
            logger.log(TRACE, "%s: %s", name, value)
            try:
                changes = fold(value)
            except (TypeError, ValueError) as exc:  # a malformed update must not end the feed
                logger.debug("ignored a %s update: %s", name, exc)
                continue
            if changes:
                with self._lock:
                    self._telemetry = dataclasses.replace(self._telemetry, **changes)

    async def follow_ground_truth(self, direct: Any, name: str) -> None:
        """Fold every ``name`` message (HIL_STATE_QUATERNION / SIM_STATE) from MAVSDK's
        MavlinkDirect plugin into ``ground_truth`` (call on the event loop)."""
        async for message in direct.subscribe_message(name):
            try:
                truth = ground_truth_from(name, json.loads(message.fields_json),
                                          self._clock.now())
            except (TypeError, ValueError, KeyError) as exc:
                logger.debug("ignored a %s message: %s", name, exc)
                continue
            if truth is not None:
                with self._lock:
                    self._telemetry = dataclasses.replace(self._telemetry, ground_truth=truth)

    # ---- one fold per subscription: the Telemetry fields it changes -----------------------

    def _local(self, value: Any) -> dict:
        p, v = value.position, value.velocity
        self._position = (p.north_m, p.east_m, p.down_m)
        return {"pose": self._pose(), "position_time_s": self._clock.now(),
                "velocity_ned_m_s": (v.north_m_s, v.east_m_s, v.down_m_s)}

    def _quaternion(self, q: Any) -> dict:
        self._attitude = euler_from_quaternion(q.w, q.x, q.y, q.z)
        changes = {"pose": self._pose(), "attitude_time_s": self._clock.now()}
        if q.timestamp_us:
            changes["boot_time_s"] = q.timestamp_us / 1e6
        return changes

    def _distance(self, value: Any) -> dict:
        if not _is_downward(value.orientation):
            return {}
        cm = [round(x * 100.0) if math.isfinite(x) else 0 for x in (
            value.current_distance_m, value.minimum_distance_m, value.maximum_distance_m)]
        return {"distance_m": distance_reading_m(*cm), "distance_time_s": self._clock.now()}

    def _landed(self, state: Any) -> dict:
        try:  # MAVSDK's LandedState numbers are MAV_LANDED_STATE's
            landed = LandedState(int(state))
        except ValueError:
            landed = LandedState.UNDEFINED
        return {"landed_state": landed, "landed_state_time_s": self._clock.now()}

    def _mode(self, mode: Any) -> dict:
        return {"mode": mode_name(self._autopilot, mode), "heartbeat_time_s": self._clock.now()}

    def _global(self, value: Any) -> dict:
        if not math.isfinite(value.absolute_altitude_m):
            return {}
        return {"altitude_amsl_m": value.absolute_altitude_m,
                "relative_altitude_m": value.relative_altitude_m,
                "global_position_time_s": self._clock.now()}

    def _status_text(self, value: Any) -> dict:
        text = str(value.text).strip()
        return {"status_text": text, "status_text_time_s": self._clock.now()} if text else {}

    def _pose(self) -> Pose | None:
        if self._position is None or self._attitude is None:
            return None
        roll, pitch, yaw = self._attitude
        return Pose(*self._position, roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw)
