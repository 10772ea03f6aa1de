"""The flight controller's latest state as a plain value, independent of the MAVLink library.

Every field is None (the landed state UNDEFINED) until its first message arrives; each group
carries the clock time (``Clock.now()``) at which the client received it, so a caller can judge
freshness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import TYPE_CHECKING

from sitl.pose import Pose

if TYPE_CHECKING:
    from companion.fc.ground_truth import GroundTruth

# PX4 reports 0 before takeoff and 65524-65535 cm (wrapped / out of range) after touchdown.
_FIRST_SENTINEL_CM = 65524


class LandedState(IntEnum):
    """MAV_LANDED_STATE values (EXTENDED_SYS_STATE)."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


@dataclass(frozen=True, slots=True)
class Telemetry:
    """Latest pose, velocity, rangefinder, landed state, arming and mode, with receive times.

    ``pose``: position from LOCAL_POSITION_NED, attitude from ATTITUDE or ATTITUDE_QUATERNION
    (whichever came last); None until both have arrived. ``distance_m`` is the latest downward
    DISTANCE_SENSOR reading, None when that reading is invalid; ``distance_time_s`` is when it
    arrived (valid or not). ``altitude_amsl_m`` / ``relative_altitude_m`` come from
    GLOBAL_POSITION_INT; ``boot_time_s`` is the vehicle's own time since boot (time_boot_ms of
    the latest message that had one), the clock to trust with a sped-up SITL. ``prearm_ok`` is
    SYS_STATUS's pre-arm-check health bit, None while the autopilot does not report it.
    ``status_text`` is the latest STATUSTEXT, what an arming refusal is explained by.
    ``ground_truth`` is the simulator's true state (``request_ground_truth()``; SITLs only).
    """

    pose: Pose | None = None
    position_time_s: float | None = None
    attitude_time_s: float | None = None
    velocity_ned_m_s: tuple[float, float, float] | None = None
    distance_m: float | None = None
    distance_time_s: float | None = None
    landed_state: LandedState = LandedState.UNDEFINED
    landed_state_time_s: float | None = None
    armed: bool | None = None
    mode: str | None = None
    heartbeat_time_s: float | None = None
    altitude_amsl_m: float | None = None
    relative_altitude_m: float | None = None
    global_position_time_s: float | None = None
    prearm_ok: bool | None = None
    boot_time_s: float | None = None
    status_text: str | None = None   # the autopilot's latest STATUSTEXT ("Preflight Fail: ...")
    status_text_time_s: float | None = None
    ground_truth: GroundTruth | None = None  # a SITL's true state, once requested

    @property
    def pose_time_s(self) -> float | None:
        """When the pose was last complete: the older of its position and attitude times."""
        if self.position_time_s is None or self.attitude_time_s is None:
            return None
        return min(self.position_time_s, self.attitude_time_s)


def distance_reading_m(current_cm: int, min_cm: int, max_cm: int) -> float | None:
    """A DISTANCE_SENSOR reading in metres, or None when it is not a real measurement.

    Invalid: 0 (PX4 before takeoff), the 65524-65535 cm sentinels (PX4 after touchdown), and
    anything outside the sensor's own [min, max] (a max of 0 means the sensor gave none).
    """
    if current_cm <= 0 or current_cm >= _FIRST_SENTINEL_CM:
        return None
    if current_cm < min_cm or (max_cm > 0 and current_cm > max_cm):
        return None
    return current_cm / 100.0


def euler_from_quaternion(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in radians, ZYX order, from a unit quaternion (MAVLink q1..q4)."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw
