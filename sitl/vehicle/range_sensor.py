"""The downward rangefinder behind DISTANCE_SENSOR, and PX4's way of reporting it.

``measure_range_m`` is the one place the vehicle reads its range. Until the world's
``sitl/rangefinder.py`` lands, it is the geometric range along the body z axis (camera axis)
to flat ground: altitude / (cos roll * cos pitch), None when out of [min, max] or tilted past
the horizon.

PX4 quirks (DESIGN), mimicked when ``px4_quirks`` is set: the reading is 0 before the first
takeoff, and on the ground after a touchdown it reads a wrapped small negative value
(65524 cm); out of range is UINT16_MAX. Clients must treat both as invalid.
"""

from __future__ import annotations

import math

from sitl.pose import Pose

MIN_RANGE_M = 0.0
MAX_RANGE_M = 100.0
UINT16_MAX = 65535
_WRAPPED_AFTER_TOUCHDOWN_CM = (-12) & 0xFFFF


def measure_range_m(pose: Pose) -> float | None:
    tilt_cos = math.cos(pose.roll_rad) * math.cos(pose.pitch_rad)
    if tilt_cos <= 0.0:
        return None
    distance = max(pose.altitude_m, 0.0) / tilt_cos
    return distance if MIN_RANGE_M <= distance <= MAX_RANGE_M else None


def distance_sensor_cm(range_m: float | None, *, ever_airborne: bool, on_ground: bool,
                       px4_quirks: bool) -> int:
    """The DISTANCE_SENSOR.current_distance field for a reading."""
    if px4_quirks and not ever_airborne:
        return 0
    if px4_quirks and on_ground:
        return _WRAPPED_AFTER_TOUCHDOWN_CM
    if range_m is None:
        return UINT16_MAX
    return min(int(round(range_m * 100.0)), UINT16_MAX - 1)
