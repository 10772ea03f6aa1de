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
import math
from typing import TYPE_CHECKING

from companion.clock import Clock
from companion.fc import FlightController
from sitl.geo import GeoPoint
from sitl.pose import Pose, clamp_abs

if TYPE_CHECKING:
    from sitl.vehicle.vehicle import SimulatedVehicle

log = logging.getLogger(__name__)

GROUND_TRUTH = "ground_truth"
ESTIMATE = "estimate"
GROUND_TRUTH_WAIT_S = 2.0   # how long a SITL gets to send its first ground truth
GROUND_TRUTH_STALE_S = 0.5  # older than this: the truth stopped coming (no pose, not a guess)
SMOOTHING_S = 0.5           # of the true position's encoding steps (PositionSmoother)
SMOOTH_WITHIN_M = 0.012     # ... never further than this from the reading (a step: 1.1 cm)
SMOOTH_RESET_M = 0.3        # a reading this far from the prediction restarts the smoothing


class PositionSmoother:
    """The true position without the steps of its encoding. SITLs send it as degE7 integers:
    1.1 cm north, 0.75 cm east here, so a slowly moving vehicle jumps a centimetre at a time;
    rendered as it comes, the pad jumps in the image and the DUT's speed estimate (a 0.2 s
    low-pass of the pad's motion) spikes past its 0.05 m/s hand-over limit at every step
    (ArduCopter hovered at H_L for 100 s that way). The same messages carry the exact velocity:
    each sample is predicted from the last by it, then pulled toward the new reading with a
    time constant of ``time_constant_s``, which averages the steps away without lag, and kept
    within ``within_m`` of the reading per axis (a step, and a little)."""

    def __init__(self, time_constant_s: float = SMOOTHING_S, within_m: float = SMOOTH_WITHIN_M,
                 reset_m: float = SMOOTH_RESET_M, max_gap_s: float = GROUND_TRUTH_STALE_S) -> None:
        self._tau, self._within_m = time_constant_s, within_m
        self._reset_m, self._max_gap_s = reset_m, max_gap_s
        self._state: tuple[float, tuple[float, float, float], tuple[float, float, float]] \
            | None = None

    def update(self, time_s: float, position: tuple[float, float, float],
               velocity: tuple[float, float, float]) -> tuple[float, float, float]:
        """The smoothed position at ``time_s`` given a new (or the same) reading there."""
        state = self._state
        if state is not None and time_s == state[0]:
            return state[1]
        if state is None or not 0.0 < time_s - state[0] <= self._max_gap_s:
            smoothed = position
        else:
            dt = time_s - state[0]
            predicted = tuple(p + (v0 + v) / 2.0 * dt
                              for p, v0, v in zip(state[1], state[2], velocity))
            if math.dist(predicted, position) > self._reset_m:
                smoothed = position  # a jump no motion explains: start again from it
            else:
                gain = dt / (self._tau + dt)
                # never further from the reading than its encoding can be off (receipt times
                # jitter, so a prediction may be wrong; the reading is right to a step)
                smoothed = tuple(m + clamp_abs(q + gain * (m - q) - m, self._within_m)
                                 for q, m in zip(predicted, position))
        self._state = (time_s, smoothed, velocity)
        return smoothed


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
        self._smoother = PositionSmoother()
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
        # carried forward to now by the sample's own motion, less its encoding steps
        raw = truth.pose(self._pad, truth.time_s)
        smoothed = self._smoother.update(truth.time_s, (raw.north_m, raw.east_m, raw.down_m),
                                         truth.velocity_ned_m_s)
        now_pose = truth.pose(self._pad, now)
        return Pose(now_pose.north_m + smoothed[0] - raw.north_m,
                    now_pose.east_m + smoothed[1] - raw.east_m,
                    now_pose.down_m + smoothed[2] - raw.down_m,
                    now_pose.roll_rad, now_pose.pitch_rad, now_pose.yaw_rad)

    def estimate(self) -> Pose | None:
        """Where the autopilot believes it is, in the pad's frame."""
        estimate = self._fc.telemetry.pose
        if estimate is None:
            return None
        north0, east0 = self._estimate_origin
        return Pose(estimate.north_m - north0, estimate.east_m - east0, estimate.down_m,
                    estimate.roll_rad, estimate.pitch_rad, estimate.yaw_rad)
