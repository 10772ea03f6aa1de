"""What the PS part of the DUT reads off one frame: the pad's place and heading in the image.

Conventions (DESIGN.md): ``x_px``, ``y_px`` are the pad's centre minus the image centre, x to the
right, y down; ``theta_rad`` is the direction from the rectangle's centroid to the square's,
clockwise from the image's up direction, in (-pi, pi].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True, slots=True)
class PadMeasurement:
    x_px: float
    y_px: float
    theta_rad: float


class PadDetector(Protocol):
    """Anything that finds the pad in a frame given the expected sizes (the `C`/`S` values)."""

    def measure(self, frame: np.ndarray, ring_px: int, square_px: int) -> PadMeasurement | None:
        """The pad in ``frame`` (BGR or grey uint8), or None when no consistent pad is seen."""
        ...
