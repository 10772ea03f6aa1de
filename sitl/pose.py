"""A rigid-body pose in the world frame, shared by the vehicle, the camera and the companion.

World frame NED (x north, y east, z down) with the pad's centre at the origin unless configured;
body frame FRD. Attitude as ZYX Euler angles (yaw, then pitch, then roll), radians, yaw clockwise
from north seen from above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Pose:
    north_m: float = 0.0
    east_m: float = 0.0
    down_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0

    @property
    def altitude_m(self) -> float:
        """Height above the ground plane (z = 0)."""
        return -self.down_m

    @property
    def position_ned(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m, self.down_m])

    def rotation_world_from_body(self) -> np.ndarray:
        """R_WB: maps a body-frame (FRD) vector into the world frame (NED)."""
        return rotation_from_euler(self.roll_rad, self.pitch_rad, self.yaw_rad)

    @classmethod
    def from_cli(cls, north_m: float, east_m: float, altitude_m: float, yaw_deg: float,
                 roll_deg: float = 0.0, pitch_deg: float = 0.0) -> "Pose":
        """A pose as the CLI states it: metres from the pad, altitude above ground, degrees."""
        return cls(north_m, east_m, -altitude_m, math.radians(roll_deg),
                   math.radians(pitch_deg), math.radians(yaw_deg))


def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """ZYX (yaw-pitch-roll) rotation matrix R = Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def clamp_abs(value: float, limit: float) -> float:
    """``value`` within -limit..limit."""
    return min(max(value, -limit), limit)


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle into (-pi, pi]."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped
