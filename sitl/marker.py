"""The landing pad: one parameter set for its geometry, its expected image sizes, and its print.

Pad frame: origin at the pad's centre (the ring's centre, which is also the midpoint of the
square's and the rectangle's centroids), ``x`` forward along the pad's heading (from the
rectangle's centroid to the square's), ``y`` to the right, metres. The marker is black on a white
square sheet. The rectangle lies across the axis (its long side perpendicular to the heading):
with the reference proportions a rectangle 2.5 squares long along the axis would not fit inside
the ring next to the square.

Shapes are drawn from signed distance functions, so any raster of the pad (the printable file,
the renderer's ground maps) is anti-aliased symmetrically and keeps the figures' centroids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sitl.camera import CameraParams

#: The reference lookup table's constant: ring size [px] = 1096.67 / altitude [m] at f = 640 px.
REFERENCE_RING_PX_M = 1096.67
REFERENCE_FOCAL_PX = 640.0
#: The protocol's ``C``/``S`` frames carry three digits.
MAX_SIZE_PX = 999

INCH_M = 0.0254


@dataclass(frozen=True, slots=True)
class MarkerParams:
    """Geometry of the landing pad, metres (DESIGN.md defaults)."""

    ring_inner_radius_m: float = 0.70
    ring_outer_diameter_m: float = REFERENCE_RING_PX_M / REFERENCE_FOCAL_PX
    square_side_m: float = REFERENCE_RING_PX_M / REFERENCE_FOCAL_PX / 5.0
    #: Rectangle size across the pad's axis (its long side) and along it (its short side):
    #: bounding box 1 : 2.5, area 2.5 squares.
    rect_length_m: float = 2.5 * REFERENCE_RING_PX_M / REFERENCE_FOCAL_PX / 5.0
    rect_width_m: float = REFERENCE_RING_PX_M / REFERENCE_FOCAL_PX / 5.0
    #: Distance from the pad's centre to the square's centroid (ahead) and to the rectangle's
    #: centroid (behind); equal, so the centre is their midpoint.
    part_offset_m: float = 0.30
    #: Side of the white square sheet the marker is printed on.
    sheet_side_m: float = 1.90

    def __post_init__(self) -> None:
        for name in ("ring_inner_radius_m", "ring_outer_diameter_m", "square_side_m",
                     "rect_length_m", "rect_width_m", "part_offset_m", "sheet_side_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"MarkerParams.{name} must be a positive number, got {value}")
        if self.ring_inner_radius_m >= self.ring_outer_radius_m:
            raise ValueError("MarkerParams: the ring's inner radius must be below its outer radius")
        if self.rect_length_m <= self.square_side_m:
            raise ValueError("MarkerParams: the rectangle must be longer than the square")
        d, hs = self.part_offset_m, self.square_side_m / 2
        if d - hs <= -d + self.rect_width_m / 2:
            raise ValueError("MarkerParams: the square and the rectangle overlap")
        corners = (math.hypot(d + hs, hs), math.hypot(d + self.rect_width_m / 2,
                                                      self.rect_length_m / 2))
        if max(corners) >= self.ring_inner_radius_m:
            raise ValueError("MarkerParams: the square and the rectangle must fit inside the ring")
        if self.sheet_side_m < self.ring_outer_diameter_m:
            raise ValueError("MarkerParams: the sheet must hold the ring")

    @property
    def ring_outer_radius_m(self) -> float:
        return self.ring_outer_diameter_m / 2.0

    @property
    def square_centroid_m(self) -> tuple[float, float]:
        """The square's centroid in the pad frame (x forward, y right)."""
        return (self.part_offset_m, 0.0)

    @property
    def rect_centroid_m(self) -> tuple[float, float]:
        """The rectangle's centroid in the pad frame (x forward, y right)."""
        return (-self.part_offset_m, 0.0)

    def scaled(self, factor: float) -> "MarkerParams":
        """The same pad at ``factor`` times the size (e.g. a smaller print for a test flight)."""
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"scale factor must be positive, got {factor}")
        return replace(self, **{name: getattr(self, name) * factor for name in (
            "ring_inner_radius_m", "ring_outer_diameter_m", "square_side_m", "rect_length_m",
            "rect_width_m", "part_offset_m", "sheet_side_m")})

    def figures_sdf(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Signed distance [m] to the black figures (negative inside) at pad-frame points."""
        ring = np.maximum(np.hypot(x_m, y_m) - self.ring_outer_radius_m,
                          self.ring_inner_radius_m - np.hypot(x_m, y_m))
        hs = self.square_side_m / 2
        square = box_sdf(x_m - self.part_offset_m, y_m, hs, hs)
        rect = box_sdf(x_m + self.part_offset_m, y_m, self.rect_width_m / 2,
                       self.rect_length_m / 2)
        return np.minimum(ring, np.minimum(square, rect))

    def sheet_sdf(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Signed distance [m] to the white sheet (negative on it)."""
        half = self.sheet_side_m / 2
        return box_sdf(x_m, y_m, half, half)


def box_sdf(x: np.ndarray, y: np.ndarray, half_x: float, half_y: float) -> np.ndarray:
    """Signed distance to an axis-aligned box centred at the origin (negative inside)."""
    qx = np.abs(x) - half_x
    qy = np.abs(y) - half_y
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    return outside + np.minimum(np.maximum(qx, qy), 0.0)


def coverage(sdf: np.ndarray, pixel_m: float) -> np.ndarray:
    """Fraction of a pixel of side ``pixel_m`` inside a shape, from its signed distance.

    A one-pixel linear ramp across the edge: symmetric, so blobs keep their centroids.
    """
    return np.clip(0.5 - sdf / pixel_m, 0.0, 1.0)


def expected_sizes_px(altitude_m: float, marker: MarkerParams | None = None,
                      camera: "CameraParams | None" = None) -> tuple[int, int]:
    """Ring and square sizes [px] at ``altitude_m`` for a nadir view, as the DUT expects them.

    Ring size = f * ring outer diameter / altitude (1096.67 / altitude for the defaults, the
    reference's lookup table), square size = f * square side / altitude (ring / 5 for the
    defaults); rounded and clamped to the protocol's 0..999.
    """
    if not (math.isfinite(altitude_m) and altitude_m > 0):
        raise ValueError(f"altitude must be a positive number of metres, got {altitude_m}")
    marker = marker or MarkerParams()
    focal = camera.focal_px if camera is not None else REFERENCE_FOCAL_PX
    ring = focal * marker.ring_outer_diameter_m / altitude_m
    square = focal * marker.square_side_m / altitude_m
    return (min(MAX_SIZE_PX, round(ring)), min(MAX_SIZE_PX, round(square)))


def marker_image(marker: MarkerParams, pixel_m: float, rows_per_chunk: int = 512) -> np.ndarray:
    """The sheet as a grey uint8 image (white sheet, black figures), heading up, ``pixel_m``/px."""
    if not (math.isfinite(pixel_m) and pixel_m > 0):
        raise ValueError(f"pixel size must be positive, got {pixel_m}")
    side = max(1, round(marker.sheet_side_m / pixel_m))
    if side > 40000:
        raise ValueError(f"the print would be {side} px square: lower the dpi")
    # Pixel centres; image row 0 is the pad's forward end (heading up), columns go right.
    coords = (np.arange(side) + 0.5) * pixel_m - side * pixel_m / 2
    out = np.empty((side, side), np.uint8)
    for start in range(0, side, rows_per_chunk):
        x = -coords[start:start + rows_per_chunk, None]
        y = coords[None, :]
        black = coverage(marker.figures_sdf(x, y), pixel_m)
        out[start:start + rows_per_chunk] = np.round(255.0 * (1.0 - black)).astype(np.uint8)
    return out


def write_marker(path: str, marker: MarkerParams, size_m: float | None = None,
                 dpi: float = 100.0) -> MarkerParams:
    """Write the pad for printing at true scale: ``.png`` (dpi recorded) or ``.pdf`` (vector).

    ``size_m`` is the printed sheet's side (default: the marker's own); the marker is scaled to
    it, and the scaled parameters are returned (use them for the expected sizes in flight).
    """
    size_m = marker.sheet_side_m if size_m is None else size_m
    if not (math.isfinite(size_m) and size_m > 0):
        raise ValueError(f"--size-m must be a positive number of metres, got {size_m}")
    if not (math.isfinite(dpi) and dpi > 0):
        raise ValueError(f"--dpi must be positive, got {dpi}")
    printed = marker.scaled(size_m / marker.sheet_side_m)
    suffix = path.lower().rsplit(".", 1)[-1] if "." in path else ""
    if suffix == "png":
        _write_png(path, printed, dpi)
    elif suffix == "pdf":
        _write_pdf(path, printed)
    else:
        raise ValueError(f"marker output must end in .png or .pdf, got {path!r}")
    return printed


def _write_png(path: str, marker: MarkerParams, dpi: float) -> None:
    import matplotlib.image

    grey = marker_image(marker, INCH_M / dpi)
    matplotlib.image.imsave(path, np.repeat(grey[:, :, None], 3, axis=2), dpi=dpi)


def _write_pdf(path: str, marker: MarkerParams) -> None:
    from matplotlib.figure import Figure
    from matplotlib.patches import Annulus, Rectangle

    side_in = marker.sheet_side_m / INCH_M
    fig = Figure(figsize=(side_in, side_in))
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    half = marker.sheet_side_m / 2
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_axis_off()
    # Page coordinates: right = pad y, up = pad x (heading up).
    r_out = marker.ring_outer_radius_m
    ax.add_patch(Annulus((0.0, 0.0), r_out, r_out - marker.ring_inner_radius_m,
                         color="black", linewidth=0))
    hs = marker.square_side_m / 2
    ax.add_patch(Rectangle((-hs, marker.part_offset_m - hs), 2 * hs, 2 * hs,
                           color="black", linewidth=0))
    ax.add_patch(Rectangle((-marker.rect_length_m / 2, -marker.part_offset_m
                            - marker.rect_width_m / 2), marker.rect_length_m,
                           marker.rect_width_m, color="black", linewidth=0))
    fig.savefig(path, format="pdf")
