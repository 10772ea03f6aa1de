"""The simulator's true state of the vehicle, as a SITL reports it on request.

PX4 SITL sends HIL_STATE_QUATERNION (message 115), ArduPilot SITL SIM_STATE (message 108),
each once asked with SET_MESSAGE_INTERVAL (docs/real_autopilots.md); the built-in vehicle in
its own process does the same. A real flight controller sends neither: its pose is only the
estimate. Both backends hand the message's fields, by MAVLink name, to :func:`ground_truth_from`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from companion.fc.telemetry import euler_from_quaternion
from sitl.geo import GeoPoint, ned_from_geo
from sitl.pose import Pose, wrap_angle

# The message each autopilot's SITL answers SET_MESSAGE_INTERVAL with, by personality name.
GROUND_TRUTH_MESSAGES = {"px4": ("HIL_STATE_QUATERNION", 115), "ardupilot": ("SIM_STATE", 108)}


@dataclass(frozen=True, slots=True)
class GroundTruth:
    """Where the simulated body really is, how it is turned and how it moves."""

    position: GeoPoint
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    velocity_ned_m_s: tuple[float, float, float]
    body_rates_rad_s: tuple[float, float, float]  # roll, pitch, yaw rate (FRD)
    time_s: float  # clock time it was received

    def pose(self, origin: GeoPoint, now_s: float, max_ahead_s: float = 0.1) -> Pose:
        """The pose in the local NED frame of ``origin`` at ``now_s``, carried forward from
        when it was received by its velocity and rates (at most ``max_ahead_s``): the camera
        sees the vehicle where it is now, not where the last sample left it."""
        ahead = min(max(now_s - self.time_s, 0.0), max_ahead_s)
        north, east, down = ned_from_geo(self.position, origin)
        vn, ve, vd = self.velocity_ned_m_s
        p, q, r = self.body_rates_rad_s
        # Body rates as Euler rates: exact for a level body, close at landing tilts.
        return Pose(north + vn * ahead, east + ve * ahead, down + vd * ahead,
                    self.roll_rad + p * ahead, self.pitch_rad + q * ahead,
                    wrap_angle(self.yaw_rad + r * ahead))


def ground_truth_from(name: str, fields: Mapping[str, Any], now_s: float) -> GroundTruth | None:
    """The ground truth carried by message ``name`` with ``fields``; None for another message
    or one without a usable position."""
    if name == "HIL_STATE_QUATERNION":
        w, x, y, z = fields["attitude_quaternion"]
        lat, lon = fields["lat"] / 1e7, fields["lon"] / 1e7
        alt = fields["alt"] / 1000.0
        velocity = tuple(fields[k] / 100.0 for k in ("vx", "vy", "vz"))
        rates = tuple(float(fields[k]) for k in ("rollspeed", "pitchspeed", "yawspeed"))
    elif name == "SIM_STATE":
        w, x, y, z = (fields[k] for k in ("q1", "q2", "q3", "q4"))
        # lat_int/lon_int (degE7) are a newer extension. The float lat/lon are degrees by the
        # spec, but ArduPilot SITL fills them with degE7 values: a magnitude over 180 says so.
        if fields.get("lat_int") or fields.get("lon_int"):
            lat, lon = fields["lat_int"] / 1e7, fields["lon_int"] / 1e7
        else:
            lat, lon = float(fields["lat"]), float(fields["lon"])
            if abs(lat) > 180.0 or abs(lon) > 180.0:
                lat, lon = lat / 1e7, lon / 1e7
        alt = float(fields["alt"])
        velocity = tuple(float(fields[k]) for k in ("vn", "ve", "vd"))
        rates = tuple(float(fields[k]) for k in ("xgyro", "ygyro", "zgyro"))
    else:
        return None
    values = (w, x, y, z, lat, lon, alt, *velocity, *rates)
    if not all(math.isfinite(v) for v in values) or (lat == 0.0 and lon == 0.0):
        return None  # before the simulator has a position
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not norm > 0.5:
        return None
    roll, pitch, yaw = euler_from_quaternion(w / norm, x / norm, y / norm, z / norm)
    return GroundTruth(GeoPoint(lat, lon, alt), roll, pitch, yaw, velocity, rates, now_s)
