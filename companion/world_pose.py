"""Where the vehicle is, for the camera, the rangefinder, the geofence and the landing error.

A real camera sees the real vehicle, so the world is rendered from the true pose wherever one
exists: the built-in vehicle's own state in this process, or a SITL's ground truth
(HIL_STATE_QUATERNION from PX4, SIM_STATE from ArduPilot; ``fc.request_ground_truth()``). Only
a real flight controller, which has none, leaves the autopilot's estimate
(LOCAL_POSITION_NED + attitude). :attr:`WorldPose.source` says which was used.

Frames: the pad's centre is the origin, heading north (docs/real_autopilots.md). With ground
truth the pad lies where the vehicle stood, on the ground, when the trial was anchored (it
boots on the pad); with the estimate alone, at the origin of the autopilot's local frame.
:meth:`WorldPose.estimate` is the autopilot's belief in the same pad frame (its local position
less where it believed it stood at the anchor), for the estimate's own landing error.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from companion.clock import Clock
from companion.fc import FlightController
from sitl.geo import GeoPoint
from sitl.pose import Pose

if TYPE_CHECKING:
    from sitl.vehicle.vehicle import SimulatedVehicle

log = logging.getLogger(__name__)

GROUND_TRUTH = "ground_truth"
ESTIMATE = "estimate"
GROUND_TRUTH_WAIT_S = 2.0   # how long a SITL gets to send its first ground truth
GROUND_TRUTH_STALE_S = 0.5  # older than this: the truth stopped coming (no pose, not a guess)


class WorldPose:
    """The pose the world follows, from the built-in vehicle, a SITL's ground truth or the
    estimate. Call :meth:`anchor` once, on the ground, before take-off."""

    def __init__(self, fc: FlightController, clock: Clock,
                 vehicle: "SimulatedVehicle | None" = None) -> None:
        self._fc = fc
        self._clock = clock
        self._vehicle = vehicle
        self._pad: GeoPoint | None = None          # the pad, on the Earth (ground truth)
        self._estimate_origin = (0.0, 0.0)         # where the estimate put the pad
        self.source = GROUND_TRUTH if vehicle is not None else ESTIMATE

    def anchor(self, use_ground_truth: bool = True) -> str:
        """Fix the pad under the vehicle as it stands now; returns the pose source. With an
        external autopilot, ask it for ground truth first (``use_ground_truth``) and use it if
        it comes within ``GROUND_TRUTH_WAIT_S``."""
        if self._vehicle is None and use_ground_truth:
            self._fc.request_ground_truth()
            deadline = self._clock.now() + GROUND_TRUTH_WAIT_S
            while self._fc.telemetry.ground_truth is None and self._clock.now() < deadline:
                self._fc.poll()
                self._clock.sleep(0.02)
            truth = self._fc.telemetry.ground_truth
            if truth is not None:
                self._pad = truth.position
                self.source = GROUND_TRUTH
            log.info("world pose from %s", self.source)
        estimate = self._fc.telemetry.pose
        if self._vehicle is None and estimate is not None:
            self._estimate_origin = (estimate.north_m, estimate.east_m)
        return self.source

    def pose(self) -> Pose | None:
        """The pose to render from now: true where possible; None when it is not known (no
        telemetry yet, or a ground truth that stopped coming)."""
        if self._vehicle is not None:
            return self._vehicle.pose
        if self._pad is None:
            return self._fc.telemetry.pose
        truth = self._fc.telemetry.ground_truth
        now = self._clock.now()
        if truth is None or now - truth.time_s > GROUND_TRUTH_STALE_S:
            return None
        return truth.pose(self._pad, now)

    def estimate(self) -> Pose | None:
        """Where the autopilot believes it is, in the pad's frame."""
        estimate = self._fc.telemetry.pose
        if estimate is None:
            return None
        north0, east0 = self._estimate_origin
        return Pose(estimate.north_m - north0, estimate.east_m - east0, estimate.down_m,
                    estimate.roll_rad, estimate.pitch_rad, estimate.yaw_rad)
