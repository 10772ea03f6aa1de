"""Pick the pad's ring, square and rectangle out of the PL's object list.

Rule (docs/detector.md, "PS classification"):

1. Square and rectangle candidates by area against ``S``; objects touching the frame border
   are never candidates (their centroids would be wrong).
2. A square and a rectangle form a pair when their distance, area ratio and bounding boxes match
   the marker's geometry for the heading they imply (the rectangle lies across the axis).
3. A pair is reported with its ring when a ring-sized object of ring-like fill is centred on the
   pair; the ring then also corrects the centroids' perspective bias (:mod:`zynq.ps.perspective`).
   Without a ring it is reported only when the ring the pair implies would be cut by the frame
   border (late in the descent); if the whole ring should be in view but is not seen, the pair
   is rejected. No acceptable pair: no pad.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from sitl.pose import wrap_angle
from zynq.pl.objects import (AREA, SUM_X, SUM_Y, X_MAX, X_MIN, Y_MAX, Y_MIN, PLObject,
                              objects_from_table)
from zynq.ps.geometry import PadGeometry
from zynq.ps.perspective import corrected_pad

_PAIR_CHUNK = 256  # squares per vectorised pair check


@dataclass(frozen=True, slots=True)
class PadMatch:
    """The chosen figures and the pad they give (DESIGN.md image conventions)."""

    square: PLObject
    rectangle: PLObject
    ring: PLObject | None
    x_px: float
    y_px: float
    theta_rad: float
    score: float


def _inside_frame(table: np.ndarray, width: int, height: int) -> np.ndarray:
    return ((table[:, X_MIN] > 0) & (table[:, Y_MIN] > 0)
            & (table[:, X_MAX] < width - 1) & (table[:, Y_MAX] < height - 1))


def _between(values: np.ndarray, expected: float, factor: float) -> np.ndarray:
    return (values >= expected / factor) & (values <= expected * factor)


def _near(measured: float, expected: float, rel: float, slack: float) -> float | None:
    """Relative error if ``measured`` is within ``rel * expected + slack`` of it, else None."""
    error = abs(measured - expected)
    if error > rel * expected + slack:
        return None
    return error / max(expected, 1.0)


class PadClassifier:
    """Finds the pad among objects, given the expected ring and square sizes in pixels."""

    def __init__(self, geometry: PadGeometry | None = None) -> None:
        self.geometry = geometry or PadGeometry()

    def match(self, table: np.ndarray, ring_px: int, square_px: int,
              frame_size: tuple[int, int]) -> PadMatch | None:
        """The best consistent pad in ``table`` (objects of a ``frame_size`` = (w, h) frame)."""
        if ring_px <= 0 or square_px <= 0:
            raise ValueError(f"expected sizes must be positive, got C={ring_px} S={square_px}")
        g = self.geometry
        width, height = frame_size
        inside = _inside_frame(table, width, height)
        area = table[:, AREA].astype(float)
        size2 = g.size_tolerance ** 2
        square_rows = table[inside & _between(area, square_px ** 2, size2)]
        rect_rows = table[inside & _between(area, g.rect_area_sq * square_px ** 2, size2)]
        if not len(square_rows) or not len(rect_rows):
            return None
        box_w = table[:, X_MAX] - table[:, X_MIN] + 1
        box_h = table[:, Y_MAX] - table[:, Y_MIN] + 1
        fill = area / (box_w * box_h)
        rings = objects_from_table(table[
            inside & _between(box_w, ring_px, g.size_tolerance)
            & _between(box_h, ring_px, g.size_tolerance)
            & _between(fill, g.ring_fill, 1.0 + 2.0 * g.shape_tolerance)])
        squares, rects = objects_from_table(square_rows), objects_from_table(rect_rows)
        best: PadMatch | None = None
        for i, j in self._plausible_pairs(square_rows, rect_rows):
            square, rect = squares[i], rects[j]
            score = self._pair_score(square, rect)
            if score is None:
                continue
            candidate = self._with_ring(square, rect, score, rings, ring_px, square_px,
                                        frame_size)
            if candidate is not None and (best is None or _better(candidate, best)):
                best = candidate
        return best

    def _plausible_pairs(self, squares: np.ndarray,
                         rects: np.ndarray) -> Iterator[tuple[int, int]]:
        """(square, rectangle) row indices, in row-major order, of the pairs whose centroid
        distance and area ratio could pass :meth:`_pair_score`: the same two checks for many
        pairs at once, with a hair of margin so that rounding never drops a pair the exact
        check would keep. A few hundred squares at a time bound the memory for noisy frames."""
        g = self.geometry
        rel, slack, hair = g.shape_tolerance, g.slack_px, 1e-6
        rect_area = rects[None, :, AREA]
        rect_x, rect_y = rects[None, :, SUM_X] / rect_area, rects[None, :, SUM_Y] / rect_area
        expected_ratio = math.sqrt(g.rect_area_sq)
        for start in range(0, len(squares), _PAIR_CHUNK):
            chunk = squares[start:start + _PAIR_CHUNK]
            sq_area = chunk[:, AREA, None]
            distance = np.hypot(chunk[:, SUM_X, None] / sq_area - rect_x,
                                chunk[:, SUM_Y, None] / sq_area - rect_y)
            expected = g.part_distance_sq * np.sqrt(sq_area)
            ratio = np.sqrt(rect_area / sq_area)
            plausible = ((np.abs(distance - expected) <= rel * expected + slack + hair)
                         & (np.abs(ratio - expected_ratio) <= rel * expected_ratio + hair))
            for i, j in zip(*np.nonzero(plausible)):
                yield start + int(i), int(j)

    def _pair_score(self, square: PLObject, rect: PLObject) -> float | None:
        """Sum of relative errors of the pair's geometry, or None if it is not the marker's."""
        g = self.geometry
        rel, slack = g.shape_tolerance, g.slack_px
        side = math.sqrt(square.area)
        dx, dy = square.cx - rect.cx, square.cy - rect.cy
        distance = math.hypot(dx, dy)
        if distance == 0.0:
            return None
        ux, uy = abs(dx) / distance, abs(dy) / distance
        # Bounding boxes the heading implies: square side-on to the axis, rectangle across it.
        square_box = (ux + uy) * side
        checks = (
            (distance, g.part_distance_sq * side),
            (math.sqrt(rect.area / square.area), math.sqrt(g.rect_area_sq)),
            (square.width, square_box), (square.height, square_box),
            (rect.width, (g.rect_width_sq * ux + g.rect_length_sq * uy) * side),
            (rect.height, (g.rect_width_sq * uy + g.rect_length_sq * ux) * side),
        )
        total = 0.0
        for i, (measured, expected) in enumerate(checks):
            error = _near(measured, expected, rel, slack if i != 1 else 0.0)
            if error is None:
                return None
            total += error
        return total

    def _with_ring(self, square: PLObject, rect: PLObject, score: float,
                   rings: tuple[PLObject, ...], ring_px: int, square_px: int,
                   frame_size: tuple[int, int]) -> PadMatch | None:
        g = self.geometry
        width, height = frame_size
        mid_x, mid_y = _centre(square, rect, g.rect_area_sq)
        # The ring this pair implies, scaled by how big the square really is.
        radius = ring_px / 2.0 * math.sqrt(square.area) / square_px
        chosen = None
        for ring in rings:
            offset = math.hypot(ring.cx - mid_x, ring.cy - mid_y)
            # Under tilt the ring's centroid leaves the pad's centre (the perspective bias).
            if offset > g.shape_tolerance * radius + g.slack_px or _near(
                    (ring.width + ring.height) / 4.0, radius, g.shape_tolerance,
                    g.slack_px) is None:
                continue
            if chosen is None or offset < math.hypot(chosen.cx - mid_x, chosen.cy - mid_y):
                chosen = ring
        if chosen is None:
            reach = radius * (1.0 + g.shape_tolerance) + g.slack_px
            whole_ring_in_view = (mid_x - reach >= 0 and mid_y - reach >= 0
                                  and mid_x + reach <= width - 1 and mid_y + reach <= height - 1)
            if whole_ring_in_view:
                return None
        heading_x, heading_y = square.cx - rect.cx, square.cy - rect.cy
        corrected = corrected_pad(square, rect, chosen, g) if chosen is not None else None
        if corrected is not None:
            (mid_x, mid_y), (heading_x, heading_y) = corrected
        theta = wrap_angle(math.atan2(heading_x, -heading_y))
        return PadMatch(square, rect, chosen, float(mid_x) - (width - 1) / 2.0,
                        float(mid_y) - (height - 1) / 2.0, theta, score)


def _centre(square: PLObject, rect: PLObject, rect_area_sq: float) -> tuple[float, float]:
    """Image of the pad's centre, the ground midpoint of the two centroids.

    Under perspective the image of a ground midpoint is the depth-weighted mean of the two
    images, and a flat figure's image area falls as depth**-3, so depth ~ (area/true area)**(-1/3).
    Against the plain midpoint this removes most of the error at low altitude and 15 deg tilt.
    """
    w_sq = square.area ** (-1.0 / 3.0)
    w_rect = (rect.area / rect_area_sq) ** (-1.0 / 3.0)
    total = w_sq + w_rect
    return ((w_sq * square.cx + w_rect * rect.cx) / total,
            (w_sq * square.cy + w_rect * rect.cy) / total)


def _better(a: PadMatch, b: PadMatch) -> bool:
    """A pair confirmed by its ring beats one without; then the lower geometry error wins."""
    if (a.ring is None) != (b.ring is None):
        return a.ring is not None
    return a.score < b.score
