"""What the PS knows about the pad: its proportions relative to the square, and the tolerances.

The DUT is told the expected ring size ``C`` (outer diameter) and square size ``S`` (side) in
pixels; everything else it expects is derived from these with the marker's proportions. The
defaults are the reference marker of DESIGN.md (``sitl.marker.MarkerParams()``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

_SQUARE_M = 1096.67 / 640.0 / 5.0


@dataclass(frozen=True, slots=True)
class PadGeometry:
    """Pad proportions (in squares) and how far a measured figure may stray from them.

    ``size_tolerance``: a figure's linear size may be this factor above or below the expected
    one (covers altitude-filter error, rounding of ``C``/``S`` and up to 15 degrees of tilt).
    ``shape_tolerance``: relative slack on bounding boxes and distances between figures, on
    top of ``slack_px`` pixels for quantisation and blur at small sizes.
    """

    rect_length_sq: float = 2.5           # rectangle's long side, across the pad's axis
    rect_width_sq: float = 1.0            # its short side, along the axis
    part_distance_sq: float = 0.60 / _SQUARE_M  # rectangle centroid -> square centroid
    ring_inner_ratio: float = 0.70 / (5.0 * _SQUARE_M / 2.0)  # inner / outer radius
    size_tolerance: float = 1.35
    shape_tolerance: float = 0.25
    slack_px: float = 2.0

    def __post_init__(self) -> None:
        for name in ("rect_length_sq", "rect_width_sq", "part_distance_sq", "slack_px"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"PadGeometry.{name} must be positive")
        if not 0 < self.ring_inner_ratio < 1:
            raise ValueError("PadGeometry.ring_inner_ratio must be in (0, 1)")
        if not self.size_tolerance > 1:
            raise ValueError("PadGeometry.size_tolerance must be above 1")
        if not 0 < self.shape_tolerance < 1:
            raise ValueError("PadGeometry.shape_tolerance must be in (0, 1)")

    @classmethod
    def from_marker(cls, marker: Any, **tolerances: float) -> "PadGeometry":
        """Proportions of a ``sitl.marker.MarkerParams`` (duck-typed: the DUT does not import
        the simulator)."""
        side = marker.square_side_m
        return cls(rect_length_sq=marker.rect_length_m / side,
                   rect_width_sq=marker.rect_width_m / side,
                   part_distance_sq=2.0 * marker.part_offset_m / side,
                   ring_inner_ratio=marker.ring_inner_radius_m / marker.ring_outer_radius_m,
                   **tolerances)

    @property
    def ring_fill(self) -> float:
        """Share of the ring's bounding box that the ring covers (pi (1 - k^2) / 4)."""
        return math.pi * (1.0 - self.ring_inner_ratio ** 2) / 4.0

    @property
    def rect_area_sq(self) -> float:
        return self.rect_length_sq * self.rect_width_sq
