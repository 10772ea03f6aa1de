"""The paper's start distribution and per-trial seeds.

Altitude U(5, 10) m; north within the pad +/- alt/3 and east within +/- alt/2, so the marker is in
view; yaw U(0, 360) degrees. Each trial's seed is derived from the campaign seed and the trial id
alone, so a trial's start and noise do not depend on how many workers run or in which order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ALTITUDE_RANGE_M = (5.0, 10.0)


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
        if not 1.0 <= alt <= 50.0:
            raise ValueError(f"start altitude must be within 1..50 m, got {alt}")
        return cls(north, east, alt, yaw % 360.0)


def trial_seed(campaign_seed: int, trial_id: int) -> int:
    """A 32-bit seed for one trial, independent of worker count and order."""
    return int(np.random.SeedSequence([campaign_seed, trial_id]).generate_state(1)[0])


def draw_start(rng: np.random.Generator) -> StartPose:
    altitude = float(rng.uniform(*ALTITUDE_RANGE_M))
    north = float(rng.uniform(-altitude / 3.0, altitude / 3.0))
    east = float(rng.uniform(-altitude / 2.0, altitude / 2.0))
    yaw = float(rng.uniform(0.0, 360.0))
    return StartPose(north, east, altitude, yaw)
