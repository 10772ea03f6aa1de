"""Before the trigger: onto the trial's start as the camera sees it, by the vehicle's true pose.

A start is a place in the world (the camera renders the true vehicle), but the autopilot flies
its position target by its estimate. PX4 v1.16 SIH's estimate put the vehicle 0.3-1.5 m off the
start at the trigger, and up to 0.9 m high or low, in 20 recorded landings (once with the pad
out of view), and its error moved by up to 0.7 m between two position targets a few seconds
apart, so aiming the target again by the miss does not converge (docs/real_autopilots.md). So in
the offboard velocity mode the landing starts in, the companion steers by the true pose onto
the start and holds it there before it triggers the DUT. Without ground truth (a real flight
controller) the estimate is all there is, and the hover is a plain zero-velocity one.
"""

from __future__ import annotations

import math

from companion.campaign.starts import StartPose
from sitl.pose import Pose, clamp_abs, wrap_angle

GAIN_PER_S = 1.0            # velocity per metre off the start
MAX_XY_M_S = 1.0
MAX_DOWN_M_S = 0.5
YAW_GAIN_PER_S = 1.5        # yaw rate per radian off the start's heading
MAX_YAW_RATE_RAD_S = 0.5
TOLERANCE_M = 0.3           # at the start: this close (the autopilots' own arrival tolerance) ...
YAW_TOLERANCE_RAD = 0.05    # ... and this close to its heading, ...
SETTLE_S = 0.5              # ... for this long without a break
TIMEOUT_S = 15.0            # then trigger anyway (with a warning): a start is not worth a trial

BodyVelocity = tuple[float, float, float, float]  # forward, right, down (m/s), yaw rate (rad/s)


def toward_start(start: StartPose, truth: Pose) -> tuple[BodyVelocity, bool]:
    """The body-frame velocity and yaw rate that steer ``truth`` onto ``start``, and whether it is there."""
    north, east = start.north_m - truth.north_m, start.east_m - truth.east_m
    up = start.altitude_m - truth.altitude_m
    heading = wrap_angle(math.radians(start.yaw_deg) - truth.yaw_rad)
    c, s = math.cos(truth.yaw_rad), math.sin(truth.yaw_rad)
    forward, right = GAIN_PER_S * (c * north + s * east), GAIN_PER_S * (-s * north + c * east)
    speed = math.hypot(forward, right)
    if speed > MAX_XY_M_S:
        forward, right = forward * MAX_XY_M_S / speed, right * MAX_XY_M_S / speed
    velocity = (forward, right, clamp_abs(-GAIN_PER_S * up, MAX_DOWN_M_S),
                clamp_abs(YAW_GAIN_PER_S * heading, MAX_YAW_RATE_RAD_S))
    there = math.hypot(north, east, up) <= TOLERANCE_M and abs(heading) <= YAW_TOLERANCE_RAD
    return velocity, there
