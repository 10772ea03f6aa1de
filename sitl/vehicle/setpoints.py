"""SET_POSITION_TARGET_LOCAL_NED semantics, without pymavlink: frame and type mask -> world target.

Frames as PX4 (and ArduCopter) read them: LOCAL_NED (1) absolute position, NED velocity;
LOCAL_OFFSET_NED (7) position relative to the vehicle; BODY_NED (8) and BODY_OFFSET_NED (9)
position offsets and velocities rotated by the vehicle's yaw only (vz is not rotated, so a
tilted vehicle still climbs straight up). Yaw is absolute in every frame. A field that the
type mask ignores, or that is NaN, is unset. Acceleration/force setpoints are not supported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FRAME_LOCAL_NED = 1
FRAME_LOCAL_OFFSET_NED = 7
FRAME_BODY_NED = 8
FRAME_BODY_OFFSET_NED = 9
SUPPORTED_FRAMES = (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)

IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048


@dataclass(frozen=True, slots=True)
class Target:
    """A setpoint resolved into the world frame (NED, metres, m/s, radians)."""

    pos: tuple[float | None, float | None, float | None]
    vel: tuple[float | None, float | None, float | None]
    yaw: float | None
    yaw_rate: float | None
    received_s: float

    @property
    def velocity_only(self) -> bool:
        return all(p is None for p in self.pos)


def _field(value: float, ignored: bool) -> float | None:
    return None if ignored or not math.isfinite(value) else float(value)


def resolve_target(frame: int, type_mask: int, position: tuple[float, float, float],
                   velocity: tuple[float, float, float], yaw: float, yaw_rate: float,
                   vehicle_pos: list[float], vehicle_yaw: float, now_s: float) -> Target | None:
    """The world target for one message, or None when it asks for nothing this vehicle does."""
    if frame not in SUPPORTED_FRAMES:
        return None
    px = _field(position[0], bool(type_mask & IGNORE_X))
    py = _field(position[1], bool(type_mask & IGNORE_Y))
    pz = _field(position[2], bool(type_mask & IGNORE_Z))
    vx = _field(velocity[0], bool(type_mask & IGNORE_VX))
    vy = _field(velocity[1], bool(type_mask & IGNORE_VY))
    vz = _field(velocity[2], bool(type_mask & IGNORE_VZ))
    if all(v is None for v in (px, py, pz, vx, vy, vz)):
        return None
    if frame in (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED):
        c, s = math.cos(vehicle_yaw), math.sin(vehicle_yaw)
        if vx is not None or vy is not None:
            fx, fy = vx or 0.0, vy or 0.0
            vx, vy = c * fx - s * fy, s * fx + c * fy
        if px is not None or py is not None:
            fx, fy = px or 0.0, py or 0.0
            px, py = c * fx - s * fy, s * fx + c * fy
    if frame != FRAME_LOCAL_NED:
        px = None if px is None else vehicle_pos[0] + px
        py = None if py is None else vehicle_pos[1] + py
        pz = None if pz is None else vehicle_pos[2] + pz
    return Target(pos=(px, py, pz), vel=(vx, vy, vz),
                  yaw=_field(yaw, bool(type_mask & IGNORE_YAW)),
                  yaw_rate=_field(yaw_rate, bool(type_mask & IGNORE_YAW_RATE)),
                  received_s=now_s)
