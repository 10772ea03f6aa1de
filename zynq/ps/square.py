"""Square-only measurement: the pad from its square alone, for the last metre of the descent.

Below about 1.75 m camera height the rectangle (behind the pad's centre) leaves the image, but
the square (ahead of it) stays fully in view down to about 0.65 m. Its four edges give the plane's
homography, so the pad's centre (outside the square, ``part_distance_sq / 2`` sides behind its
centroid, possibly outside the image) and the heading follow exactly, tilt included; the square's
symmetry leaves the heading known only modulo 90 degrees, which the caller resolves with a prior
heading (the last full-pad one). Rules, all of which must hold (docs/detector.md):

- the object does not touch the border, its area is ``S^2`` within the size tolerance, its
  outline simplifies to a convex quadrilateral whose sides agree with each other and with ``S``;
- the rectangle it implies is cut by the frame border (otherwise the full-pad rule applies, and
  a square beside an uncut missing rectangle is not the pad);
- a band around the square, where the pad's white sheet must be, is light and clean, and clearly
  brighter than the square;
- one of the four headings is within ``max_heading_jump_rad`` of the prior.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from sitl.pose import wrap_angle
from zynq.pl.objects import AREA, X_MAX, X_MIN, Y_MAX, Y_MIN, PLObject, objects_from_table
from zynq.ps.geometry import PadGeometry

# The square's corners in square units (u forward along the heading, v right), clockwise seen
# from above: front-left, front-right, back-right, back-left.
_UNIT_CORNERS = np.array([(0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5)])


@dataclass(frozen=True, slots=True)
class SquareParams:
    """Checks of the square-only mode (shape slack comes from :class:`PadGeometry`)."""

    max_heading_jump_rad: float = 0.5   # from the prior; the ambiguity is pi/2, so < pi/4
    band_inner: float = 0.58            # white band around the square, half-widths in sides
    band_outer: float = 0.80            # (the rectangle starts 0.75 sides behind the square)
    min_band_in_view: float = 0.4       # share of the band that must be in the frame
    min_contrast: float = 48.0          # band median - square median, grey levels
    max_dark_share: float = 0.03        # band pixels darker than the midpoint level
    max_corner_cos: float = 0.35        # |cos| of the corners' angles (tilt makes them skew)
    # The PL's threshold (0.375 of a block's range) lies this far inside a blurred edge: the
    # binary figure is eroded, and the centre, 0.88 sides out, would move with the scale
    # (measured on rendered frames at 0.8-1.8 m: about 1 px of bias without it).
    edge_erosion_px: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.max_heading_jump_rad < math.pi / 4:
            raise ValueError("SquareParams.max_heading_jump_rad must be in (0, pi/4)")
        if not 0.5 < self.band_inner < self.band_outer:
            raise ValueError("SquareParams: need 0.5 < band_inner < band_outer")


@dataclass(frozen=True, slots=True)
class SquareMatch:
    """The square, its refined image corners (front-left, front-right, back-right, back-left)
    and the pad it gives (DESIGN.md image conventions)."""

    square: PLObject
    corners: np.ndarray
    x_px: float
    y_px: float
    theta_rad: float
    score: float


class SquareFinder:
    """Finds the pad's square alone, given ``S`` and a prior heading."""

    def __init__(self, geometry: PadGeometry | None = None,
                 params: SquareParams | None = None) -> None:
        self.geometry = geometry or PadGeometry()
        self.params = params or SquareParams()

    def match(self, table: np.ndarray, binary: np.ndarray, frame: np.ndarray, square_px: int,
              prior_theta_rad: float) -> SquareMatch | None:
        """The best square in ``table`` consistent with the pad, or None."""
        if square_px <= 0:
            raise ValueError(f"expected square size must be positive, got S={square_px}")
        g = self.geometry
        height, width = binary.shape
        area = table[:, AREA].astype(float)
        size2 = g.size_tolerance ** 2
        inside = ((table[:, X_MIN] > 0) & (table[:, Y_MIN] > 0)
                  & (table[:, X_MAX] < width - 1) & (table[:, Y_MAX] < height - 1))
        sized = (area >= square_px ** 2 / size2) & (area <= square_px ** 2 * size2)
        best: SquareMatch | None = None
        for square in objects_from_table(table[inside & sized]):
            found = self._one(square, binary, frame, square_px, prior_theta_rad)
            if found is not None and (best is None or found.score < best.score):
                best = found
        return best

    def _one(self, square: PLObject, binary: np.ndarray, frame: np.ndarray, square_px: int,
             prior: float) -> SquareMatch | None:
        g, p = self.geometry, self.params
        corners = _quadrilateral(square, binary, p.edge_erosion_px)
        if corners is None:
            return None
        sides = np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)
        mean_side = float(sides.mean())
        if (np.abs(sides - mean_side).max() > g.shape_tolerance * mean_side + g.slack_px
                or not square_px / g.size_tolerance <= mean_side <= square_px * g.size_tolerance):
            return None
        edges = np.roll(corners, -1, axis=0) - corners
        cosines = np.abs(np.sum(edges * np.roll(edges, 1, axis=0), axis=1)) / (
            sides * np.roll(sides, 1))
        if cosines.max() > p.max_corner_cos:
            return None
        # Four ways to put the pad's heading on the square; keep the one nearest the prior.
        options = []
        for k in range(4):
            homography = cv2.getPerspectiveTransform(
                _UNIT_CORNERS.astype(np.float32), np.roll(corners, -k, axis=0).astype(np.float32))
            sq, rc, centre = _apply(homography, [(0.0, 0.0), (-g.part_distance_sq, 0.0),
                                                 (-g.part_distance_sq / 2.0, 0.0)])
            theta = wrap_angle(math.atan2(sq[0] - rc[0], -(sq[1] - rc[1])))
            options.append((abs(wrap_angle(theta - prior)), theta, centre, homography, k))
        jump, theta, centre, homography, k = min(options, key=lambda o: o[0])
        if jump > p.max_heading_jump_rad:
            return None
        if not self._rectangle_cut(homography, binary.shape) or not self._white_band(
                homography, frame):
            return None
        score = float(np.abs(sides - mean_side).sum() / mean_side + cosines.sum())
        return SquareMatch(square, np.roll(corners, -k, axis=0), float(centre[0]) - (
            binary.shape[1] - 1) / 2.0, float(centre[1]) - (binary.shape[0] - 1) / 2.0,
            theta, score)

    def _rectangle_cut(self, homography: np.ndarray, shape: tuple[int, int]) -> bool:
        """Whether the rectangle this square implies crosses the frame border."""
        g = self.geometry
        u, du, dv = -g.part_distance_sq, g.rect_width_sq / 2.0, g.rect_length_sq / 2.0
        points = _apply(homography, [(u + du, -dv), (u + du, dv), (u - du, dv), (u - du, -dv)])
        height, width = shape
        return bool(np.any((points[:, 0] < g.slack_px) | (points[:, 1] < g.slack_px)
                           | (points[:, 0] > width - 1 - g.slack_px)
                           | (points[:, 1] > height - 1 - g.slack_px)))

    def _white_band(self, homography: np.ndarray, frame: np.ndarray) -> bool:
        """Whether the pad's white sheet surrounds the square: a light, clean band that is
        clearly brighter than the square."""
        p = self.params
        outer, inner, core = (_apply(homography, _UNIT_CORNERS * 2 * half)
                              for half in (p.band_outer, p.band_inner, 0.35))
        # Work on the band's bounding box only (the PS reads just that part of the frame).
        height, width = frame.shape[:2]
        x0, y0 = (max(0, int(math.floor(v))) for v in outer.min(axis=0))
        x1, y1 = min(width, int(math.ceil(outer[:, 0].max())) + 1), min(
            height, int(math.ceil(outer[:, 1].max())) + 1)
        if x1 <= x0 or y1 <= y0:
            return False
        crop = frame[y0:y1, x0:x1]
        grey = crop if crop.ndim == 2 else cv2.cvtColor(crop, cv2.COLOR_BGR2GRAY)
        band_mask = np.zeros(grey.shape, np.uint8)
        core_mask = np.zeros(grey.shape, np.uint8)
        _fill(band_mask, outer - (x0, y0), 1)
        _fill(band_mask, inner - (x0, y0), 0)
        _fill(core_mask, core - (x0, y0), 1)
        band, dark = grey[band_mask == 1], grey[core_mask == 1]
        expected = _polygon_area(outer) - _polygon_area(inner)
        if band.size < p.min_band_in_view * expected or dark.size == 0:
            return False
        light, black = float(np.median(band)), float(np.median(dark))
        if light - black < p.min_contrast:
            return False
        return float(np.mean(band < (light + black) / 2.0)) <= p.max_dark_share


def _quadrilateral(square: PLObject, binary: np.ndarray,
                   erosion_px: float) -> np.ndarray | None:
    """The object's outline as four corners, clockwise on screen, from lines fitted to its
    sides (sub-pixel), or None if it is not a convex quadrilateral."""
    x0, y0 = max(square.x_min - 1, 0), max(square.y_min - 1, 0)
    crop = binary[y0:square.y_max + 2, x0:square.x_max + 2]
    contours, _ = cv2.findContours(crop, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    contour = max(contours, key=cv2.contourArea)
    # The hull ignores notches: the PL may leave a hole at the edge of a large figure (a block
    # inside it without contrast that the fill rule calls background).
    hull = cv2.convexHull(contour)
    approx = cv2.approxPolyDP(hull, 0.04 * cv2.arcLength(hull, True), True)
    if len(approx) != 4:
        return None
    points = contour[:, 0, :].astype(float)
    vertices = approx[:, 0, :].astype(float)
    lines = []
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        length = float(np.hypot(*(b - a)))
        if length < 8.0:
            return None
        along = (b - a) / length
        rel = points - a
        t = rel @ along
        off = np.abs(rel[:, 0] * along[1] - rel[:, 1] * along[0])
        side = points[(off <= 2.0) & (t >= 0.15 * length) & (t <= 0.85 * length)]
        if len(side) < 0.3 * length:
            return None
        vx, vy, px, py = cv2.fitLine(side.astype(np.float32), cv2.DIST_HUBER, 0, 0.01,
                                     0.01).ravel()
        lines.append((float(vx), float(vy), float(px), float(py)))
    corners = np.array([_intersect(lines[i - 1], lines[i]) for i in range(4)])
    if np.any(~np.isfinite(corners)):
        return None
    if _polygon_area(corners) < 0:
        corners = corners[::-1]
    # The contour runs through the boundary pixels' centres: the figure's edge is half a pixel
    # further out, plus the threshold's erosion.
    centre = corners.mean(axis=0)
    spread = np.linalg.norm(corners - centre, axis=1, keepdims=True)
    corners = centre + (corners - centre) * (1.0 + (0.5 + erosion_px) * math.sqrt(2.0) / spread)
    return corners + (x0, y0)


def _intersect(first: tuple[float, float, float, float],
               second: tuple[float, float, float, float]) -> tuple[float, float]:
    ax, ay, px, py = first
    bx, by, qx, qy = second
    det = ax * (-by) - ay * (-bx)
    if abs(det) < 1e-9:
        return (math.nan, math.nan)
    t = ((qx - px) * (-by) - (qy - py) * (-bx)) / det
    return (px + t * ax, py + t * ay)


def _apply(homography: np.ndarray, points) -> np.ndarray:
    pts = np.asarray(points, np.float64).reshape(-1, 1, 2)
    return cv2.perspectiveTransform(pts, homography).reshape(-1, 2)


def _polygon_area(points: np.ndarray) -> float:
    """Shoelace area; positive when the points run clockwise on screen (y down)."""
    x, y = points[:, 0], points[:, 1]
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) / 2.0)


def _fill(mask: np.ndarray, polygon: np.ndarray, value: int) -> None:
    cv2.fillPoly(mask, [np.round(polygon * 16).astype(np.int32)], value, shift=4)
