"""Undo the perspective bias of image centroids with the ring's help.

A flat figure seen under tilt is not imaged uniformly: its image centroid ``c`` misses the image
of its true centroid by ``4 * Sigma @ b`` to first order, where ``Sigma`` is the figure's image
second-moment matrix and ``b`` the gradient of log inverse depth across the image (inverse depth
is affine in image coordinates for a plane). At 3.7 m and 15 deg this moves the rectangle's
centroid along its long side by about 2 px, 1.2 deg of heading. The PL gives no second moments,
so ``Sigma`` comes from each figure's known shape and measured area. ``b`` is solved from one
2x2 system: the ring's corrected centroid must be the image of the ground midpoint of the
square's and the rectangle's corrected centroids (that midpoint, depth-weighted to first order,
is ``m - (h h^T) b`` with ``m`` the midpoint and ``h`` half the square - rectangle vector).
"""

from __future__ import annotations

import math

from zynq.pl.objects import PLObject
from zynq.ps.geometry import PadGeometry


Vector = tuple[float, float]


def corrected_pad(square: PLObject, rect: PLObject, ring: PLObject,
                  geometry: PadGeometry) -> tuple[Vector, Vector] | None:
    """The pad centre's image and the rectangle -> square vector, both bias-corrected; None if
    the system is degenerate (it is not for any real view of the pad). Plain floats: the
    matrices are 2x2 and NumPy's per-call cost would dominate the detector's PS time."""
    qx, qy, rx, ry = square.cx, square.cy, rect.cx, rect.cy
    hx, hy = (qx - rx) / 2.0, (qy - ry) / 2.0  # half the rectangle -> square vector
    length = math.hypot(hx, hy)
    if length == 0.0:
        return None
    ax, ay = hx / length, hy / length          # the pad's axis; across it: (-ay, ax)
    sigma_sq = square.area / 12.0              # Sigma = sigma * identity for square and ring
    ratio = geometry.rect_length_sq / geometry.rect_width_sq
    long, short = rect.area * ratio / 12.0, rect.area / ratio / 12.0
    # The rectangle's Sigma = long * across across^T + short * axis axis^T.
    rect_xx = long * ay * ay + short * ax * ax
    rect_xy = -long * ax * ay + short * ax * ay
    rect_yy = long * ax * ax + short * ay * ay
    k2 = geometry.ring_inner_ratio ** 2
    sigma_ring = ring.area / (math.pi * (1.0 - k2)) * (1.0 + k2) / 4.0
    # system = 4 Sigma_ring - h h^T - 2 Sigma_square - 2 Sigma_rect (symmetric)
    iso = 4.0 * sigma_ring - 2.0 * sigma_sq
    a, b, d = iso - hx * hx - 2.0 * rect_xx, -hx * hy - 2.0 * rect_xy, iso - hy * hy - 2.0 * rect_yy
    det = a * d - b * b
    if abs(det) < 1e-9:
        return None
    ex, ey = ring.cx - (qx + rx) / 2.0, ring.cy - (qy + ry) / 2.0
    bx, by = (d * ex - b * ey) / det, (a * ey - b * ex) / det
    centre = (ring.cx - 4.0 * sigma_ring * bx, ring.cy - 4.0 * sigma_ring * by)
    # (q - r) - 4 (Sigma_square - Sigma_rect) b
    heading = (qx - rx - 4.0 * ((sigma_sq - rect_xx) * bx - rect_xy * by),
               qy - ry - 4.0 * (-rect_xy * bx + (sigma_sq - rect_yy) * by))
    return centre, heading
