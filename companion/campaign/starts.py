"""The paper's start distribution and per-trial seeds.

Altitude U(5, 10) m; yaw U(0, 360) degrees; the offset from the pad within +/- alt/3 along the
vehicle's forward axis and +/- alt/2 along its right axis at that yaw. The paper's "x within
pad +/- alt/3, y within +/- alt/2, so the marker is in view" only keeps the marker in view when x
and y follow the camera's image axes (720 px forward, 1280 px right): taken north and east with a
random yaw, a third of the starts put the pad at the image's short edge or beyond. Each trial's
seed is derived from the campaign seed and the trial id alone, so a trial's start and noise do
not depend on how many workers run or in which order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ALTITUDE_RANGE_M = (5.0, 10.0)
ALTITUDE_LIMITS_M = (1.0, 50.0)  # of any start (StartPose.parse, a sweep's start range)


@dataclass(frozen=True, slots=True)
class StartPose:
    """A start as the CLI states it: metres from the pad's centre, altitude, yaw clockwise from north."""

    north_m: float
    east_m: float
    altitude_m: float
    yaw_deg: float

    @classmethod
    def parse(cls, text: str) -> "StartPose":
        """``"X,Y,ALT,YAW"`` (north m, east m, altitude m, yaw deg) -> StartPose."""
        parts = text.split(",")
        if len(parts) != 4:
            raise ValueError(f"start must be X,Y,ALT,YAW (4 numbers), got {text!r}")
        try:
            north, east, alt, yaw = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"start must be X,Y,ALT,YAW (4 numbers), got {text!r}") from None
        low, high = ALTITUDE_LIMITS_M
        if not low <= alt <= high:
            raise ValueError(f"start altitude must be within {low:g}..{high:g} m, got {alt}")
        return cls(north, east, alt, yaw % 360.0)


def trial_seed(campaign_seed: int, trial_id: int) -> int:
    """A 32-bit seed for one trial, independent of worker count and order."""
    return int(np.random.SeedSequence([campaign_seed, trial_id]).generate_state(1)[0])


def draw_start(rng: np.random.Generator,
               altitude_range_m: tuple[float, float] = ALTITUDE_RANGE_M) -> StartPose:
    altitude = float(rng.uniform(*altitude_range_m))
    forward = float(rng.uniform(-altitude / 3.0, altitude / 3.0))
    right = float(rng.uniform(-altitude / 2.0, altitude / 2.0))
    yaw_deg = float(rng.uniform(0.0, 360.0))
    yaw = math.radians(yaw_deg)
    north = forward * math.cos(yaw) - right * math.sin(yaw)
    east = forward * math.sin(yaw) + right * math.cos(yaw)
    return StartPose(north, east, altitude, yaw_deg)


def body_offset(start: StartPose) -> tuple[float, float]:
    """The start's offset from the pad along the vehicle's (forward, right) axes."""
    yaw = math.radians(start.yaw_deg)
    return (start.north_m * math.cos(yaw) + start.east_m * math.sin(yaw),
            -start.north_m * math.sin(yaw) + start.east_m * math.cos(yaw))
