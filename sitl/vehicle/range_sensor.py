"""The downward rangefinder behind DISTANCE_SENSOR, and PX4's way of reporting it.

The sensor itself is the world's :class:`sitl.rangefinder.Rangefinder` (mount, noise,
outliers, dropouts); by default the vehicle gives it PX4 SIH's reported limits, 0-100 m.

PX4 quirks (DESIGN), mimicked when ``px4_quirks`` is set: the reading is 0 before the first
takeoff, and on the ground after a touchdown it reads a wrapped small negative value
(65524 cm); out of range is UINT16_MAX. Clients must treat both as invalid.
"""

from __future__ import annotations

from sitl.rangefinder import RangefinderParams

PX4_SIH_RANGEFINDER = RangefinderParams(min_m=0.0, max_m=100.0)
UINT16_MAX = 65535
_WRAPPED_AFTER_TOUCHDOWN_CM = (-12) & 0xFFFF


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
