"""The downward rangefinder: distance along its mount axis (the body's down axis) to the ground.

It shares the camera's mount by default (DESIGN.md: "on the same mount, along the camera axis").
Readings carry seeded Gaussian noise (absolute plus a part proportional to the range), rare
outliers (a uniform reading anywhere in range, like a return off grass or a bird) and dropouts;
a reading outside ``[min_m, max_m]`` is None, as an autopilot treats an invalid distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sitl.pose import Pose


@dataclass(frozen=True, slots=True)
class RangefinderParams:
    min_m: float = 0.1
    max_m: float = 40.0
    noise_std_m: float = 0.02
    noise_rel: float = 0.005  # extra standard deviation per metre of range
    outlier_prob: float = 0.005
    dropout_prob: float = 0.01
    mount_forward_m: float = 0.5
    mount_right_m: float = 0.0
    mount_down_m: float = 0.1

    def __post_init__(self) -> None:
        if not (0.0 <= self.min_m < self.max_m and math.isfinite(self.max_m)):
            raise ValueError(f"rangefinder limits must satisfy 0 <= min < max, got "
                             f"{self.min_m}..{self.max_m}")
        if not (self.noise_std_m >= 0 and self.noise_rel >= 0):
            raise ValueError("rangefinder noise must be >= 0")
        for name in ("outlier_prob", "dropout_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"RangefinderParams.{name} must be in [0, 1]")

    @classmethod
    def ideal(cls, **overrides: float) -> "RangefinderParams":
        """No noise, no outliers, no dropouts (geometry only)."""
        values: dict[str, float] = dict(noise_std_m=0.0, noise_rel=0.0, outlier_prob=0.0,
                                        dropout_prob=0.0)
        values.update(overrides)
        return cls(**values)


class Rangefinder:
    def __init__(self, params: RangefinderParams | None = None,
                 seed: int | np.random.Generator = 0) -> None:
        self.params = params or RangefinderParams()
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    def true_distance(self, pose: Pose) -> float | None:
        """Exact distance [m] from the mount along the body's down axis to the ground plane,
        or None when the axis does not point at the ground (or the mount is below it)."""
        p = self.params
        r_wb = pose.rotation_world_from_body()
        mount = pose.position_ned + r_wb @ np.array([p.mount_forward_m, p.mount_right_m,
                                                     p.mount_down_m])
        axis_down = float(r_wb[2, 2])  # world-down component of the body's down axis
        height = -float(mount[2])
        if axis_down <= 1e-9 or height < 0:
            return None
        return height / axis_down

    def measure(self, pose: Pose) -> float | None:
        """One reading [m] with noise, outliers and dropouts; None when invalid."""
        p = self.params
        rng = self._rng
        # Draw the same random numbers for every reading so a sequence replays pose by pose.
        dropout, outlier, uniform, gauss = rng.random(), rng.random(), rng.random(), rng.normal()
        distance = self.true_distance(pose)
        if distance is None or dropout < p.dropout_prob:
            return None
        if outlier < p.outlier_prob:
            return p.min_m + uniform * (p.max_m - p.min_m)
        if not p.min_m <= distance <= p.max_m:
            return None
        reading = distance + gauss * (p.noise_std_m + p.noise_rel * distance)
        return reading if p.min_m <= reading <= p.max_m else None
