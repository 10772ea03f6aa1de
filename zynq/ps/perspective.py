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

import numpy as np

from zynq.pl.objects import PLObject
from zynq.ps.geometry import PadGeometry


def _centroid(obj: PLObject) -> np.ndarray:
    return np.array([obj.cx, obj.cy])


def corrected_pad(square: PLObject, rect: PLObject, ring: PLObject,
                  geometry: PadGeometry) -> tuple[np.ndarray, np.ndarray] | None:
    """The pad centre's image and the rectangle -> square vector, both bias-corrected; None if
    the system is degenerate (it is not for any real view of the pad)."""
    q, r, g = _centroid(square), _centroid(rect), _centroid(ring)
    mid, half = (q + r) / 2.0, (q - r) / 2.0
    length = float(np.hypot(*half))
    if length == 0.0:
        return None
    axis = half / length
    across = np.array([-axis[1], axis[0]])
    sigma_sq = square.area / 12.0 * np.eye(2)
    ratio = geometry.rect_length_sq / geometry.rect_width_sq
    sigma_rect = (rect.area * ratio / 12.0 * np.outer(across, across)
                  + rect.area / ratio / 12.0 * np.outer(axis, axis))
    k2 = geometry.ring_inner_ratio ** 2
    sigma_ring = ring.area / (math.pi * (1.0 - k2)) * (1.0 + k2) / 4.0 * np.eye(2)
    system = 4.0 * sigma_ring - np.outer(half, half) - 2.0 * sigma_sq - 2.0 * sigma_rect
    if abs(np.linalg.det(system)) < 1e-9:
        return None
    b = np.linalg.solve(system, g - mid)
    return g - 4.0 * sigma_ring @ b, (q - r) - 4.0 * (sigma_sq - sigma_rect) @ b
