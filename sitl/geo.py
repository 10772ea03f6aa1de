"""Geodetic positions and local NED metres around an origin, on the plane tangent at it.

Both the built-in vehicle (GLOBAL_POSITION_INT, HOME_POSITION, its ground-truth messages) and
the companion (ground truth from an external SITL: PX4's HIL_STATE_QUATERNION, ArduPilot's
SIM_STATE) convert between the two, so the conversion lives here once. Over the tens of metres a
landing covers the tangent plane is exact to well under a millimetre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6_371_000.0  # the mean radius PX4 and ArduPilot SITL use


@dataclass(frozen=True, slots=True)
class GeoPoint:
    """Latitude and longitude in degrees, altitude in metres above mean sea level."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


def ned_from_geo(point: GeoPoint, origin: GeoPoint) -> tuple[float, float, float]:
    """(north, east, down) metres of ``point`` from ``origin``."""
    north = math.radians(point.lat_deg - origin.lat_deg) * EARTH_RADIUS_M
    east = (math.radians(point.lon_deg - origin.lon_deg) * EARTH_RADIUS_M
            * math.cos(math.radians(origin.lat_deg)))
    return north, east, origin.alt_amsl_m - point.alt_amsl_m


def geo_from_ned(north_m: float, east_m: float, down_m: float, origin: GeoPoint) -> GeoPoint:
    """The point ``(north, east, down)`` metres from ``origin`` (inverse of :func:`ned_from_geo`)."""
    lat = origin.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = origin.lon_deg + math.degrees(
        east_m / (EARTH_RADIUS_M * math.cos(math.radians(origin.lat_deg))))
    return GeoPoint(lat, lon, origin.alt_amsl_m - down_m)
