"""The camera's ground velocity as an OPTICAL_FLOW_RAD message, for an autopilot that fuses it.

PX4's EKF2 fuses OPTICAL_FLOW_RAD by default (EKF2_OF_CTRL 1; the flow in the body frame,
SENS_FLOW_ROT 0), and takes a new flow sensor on only while disarmed, so the companion announces
its camera with a measurement of quality 0 until the vehicle arms. Both backends send these
fields, each through its own link (pymavlink's codec, MAVSDK's MavlinkDirect plugin): see
docs/flight_controller.md.
"""

from __future__ import annotations

import math

from companion.fc.bias import GroundVelocity

# What PX4 needs to see a flow sensor before arming: no flow yet (quality 0), no distance.
ANNOUNCEMENT = {"integration_time_us": 0, "integrated_x": 0.0, "integrated_y": 0.0,
                "integrated_xgyro": 0.0, "integrated_ygyro": 0.0, "integrated_zgyro": 0.0,
                "temperature": 0, "quality": 0, "time_delta_distance_us": 0, "distance": -1.0}


def announcement(now_s: float) -> dict[str, float | int]:
    """OPTICAL_FLOW_RAD's fields for the camera's presence before arming, at clock time ``now_s``."""
    return {"time_usec": int(now_s * 1e6), "sensor_id": 0, **ANNOUNCEMENT}


def flow_fields(measured: GroundVelocity, yaw_rad: float) -> dict[str, float | int] | None:
    """OPTICAL_FLOW_RAD's fields for ``measured``, seen from a body facing ``yaw_rad``: the
    ground's angular motion with the body's rotation already taken out, so the gyro integrals
    are zero. None when the measurement has no span or height to scale it by."""
    span_s = measured.to_s - measured.from_s
    if not span_s > 0 or not math.isfinite(measured.height_m) or measured.height_m <= 0:
        return None
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    forward = measured.north_m_s * c + measured.east_m_s * s
    right = -measured.north_m_s * s + measured.east_m_s * c
    # PX4 (VehicleOpticalFlow): forward = h * flow_y / dt, right = -h * flow_x / dt
    angle = span_s / measured.height_m
    return {**ANNOUNCEMENT, "time_usec": round(measured.to_s * 1e6), "sensor_id": 0,
            "integration_time_us": round(span_s * 1e6), "integrated_x": -right * angle,
            "integrated_y": forward * angle, "quality": round(255 * measured.quality)}
