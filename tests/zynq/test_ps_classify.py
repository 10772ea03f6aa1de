"""The PS rule on pads drawn with OpenCV: conventions, the cut-ring rule, and no guesses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from zynq_frames import RING, SQUARE, draw_pad

from sitl.marker import MarkerParams
from zynq.ps import MarkerDetector, PadGeometry

@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 90.0, -90.0, 180.0, -135.0])
def test_position_and_heading_follow_the_image_conventions(theta_deg) -> None:
    found = MarkerDetector().measure(draw_pad((700.0, 300.0), theta_deg), RING, SQUARE)
    assert found is not None
    # Pixel centres sit at integers: the image centre is (639.5, 359.5).
    assert found.x_px == pytest.approx(60.5, abs=0.6)
    assert found.y_px == pytest.approx(-59.5, abs=0.6)
    expected = math.radians(theta_deg)
    assert abs(math.remainder(found.theta_rad - expected, 2 * math.pi)) < math.radians(1.0)
    assert -math.pi < found.theta_rad <= math.pi


def test_ring_cut_by_the_border_leaves_square_and_rectangle_to_report() -> None:
    detection = MarkerDetector().detect(draw_pad((640.0, 640.0), 0.0), RING, SQUARE)
    assert detection.match is not None and detection.match.ring is None
    assert detection.measurement.y_px == pytest.approx(280.5, abs=0.6)


def test_missing_ring_where_it_should_be_whole_is_no_pad() -> None:
    assert MarkerDetector().measure(draw_pad((640.0, 360.0), 20.0, ring=False),
                                    RING, SQUARE) is None


@pytest.mark.parametrize("kwargs", [dict(square=False), dict(rect=False),
                                    dict(rect_along_axis=True)])
def test_incomplete_or_wrongly_shaped_pads_are_not_reported(kwargs) -> None:
    assert MarkerDetector().measure(draw_pad((640.0, 360.0), 0.0, **kwargs),
                                    RING, SQUARE) is None


def test_a_figure_cut_by_the_border_is_no_pad() -> None:
    # Square at the very top edge: its centroid would be wrong, so nothing is reported.
    assert MarkerDetector().measure(draw_pad((640.0, 45.0), 0.0), RING, SQUARE) is None


def test_empty_frame_is_no_pad() -> None:
    frame = np.full((720, 1280, 3), 128, np.uint8)
    assert MarkerDetector().measure(frame, RING, SQUARE) is None


def test_geometry_from_the_marker_matches_the_defaults() -> None:
    derived = PadGeometry.from_marker(MarkerParams())
    default = PadGeometry()
    for name in ("rect_length_sq", "rect_width_sq", "part_distance_sq", "ring_inner_ratio"):
        assert getattr(derived, name) == pytest.approx(getattr(default, name), rel=1e-6)
    assert PadGeometry.from_marker(MarkerParams(), size_tolerance=1.2).size_tolerance == 1.2
    with pytest.raises(ValueError, match="size_tolerance"):
        PadGeometry(size_tolerance=1.0)


def _object(area: int, cx: float, cy: float, width: int, height: int):
    from zynq.pl.objects import PLObject

    x0, y0 = int(cx) - width // 2, int(cy) - height // 2
    return PLObject(area, round(cx * area), round(cy * area), x0, y0, x0 + width - 1,
                    y0 + height - 1)


def _row(obj) -> list[int]:
    return [obj.area, obj.sum_x, obj.sum_y, obj.x_min, obj.y_min, obj.x_max, obj.y_max]


def test_the_vectorised_pair_check_never_drops_a_pair_the_exact_check_keeps() -> None:
    """Squares and rectangles scattered around the marker's geometry, many right at the
    tolerances: every pair _pair_score accepts must be among the plausible ones."""
    from zynq.ps.classify import PadClassifier

    classifier, g = PadClassifier(), PadGeometry()
    rng = np.random.default_rng(8)
    accepted = 0
    for _ in range(40):
        side = rng.uniform(8, 80)
        squares, rects = [], []
        for _ in range(12):
            area = int(side ** 2 * rng.uniform(0.8, 1.2))
            squares.append(_object(area, 640 + rng.normal(0, 3), 360 + rng.normal(0, 3),
                                   int(side), int(side)))
            length = g.part_distance_sq * side * rng.uniform(0.7, 1.3)
            angle = rng.uniform(0, 2 * math.pi)
            rect_area = int(g.rect_area_sq * side ** 2 * rng.uniform(0.5, 1.6))
            rects.append(_object(rect_area, 640 + length * math.cos(angle),
                                 360 + length * math.sin(angle),
                                 int(g.rect_length_sq * side), int(g.rect_width_sq * side)))
        plausible = set(classifier._plausible_pairs(np.array([_row(o) for o in squares]),
                                                    np.array([_row(o) for o in rects])))
        for i, square in enumerate(squares):
            for j, rect in enumerate(rects):
                if classifier._pair_score(square, rect) is not None:
                    accepted += 1
                    assert (i, j) in plausible
    assert accepted > 20  # the scatter reaches pairs the exact check accepts


def _corrected_pad_with_matrices(square, rect, ring, g):
    """The bias correction as its derivation writes it (perspective.py's docstring), with
    NumPy matrices: an independent oracle for the float formulation."""
    q, r, c = (np.array([o.cx, o.cy]) for o in (square, rect, ring))
    mid, half = (q + r) / 2.0, (q - r) / 2.0
    axis = half / np.hypot(*half)
    across = np.array([-axis[1], axis[0]])
    sigma_sq = square.area / 12.0 * np.eye(2)
    ratio = g.rect_length_sq / g.rect_width_sq
    sigma_rect = (rect.area * ratio / 12.0 * np.outer(across, across)
                  + rect.area / ratio / 12.0 * np.outer(axis, axis))
    k2 = g.ring_inner_ratio ** 2
    sigma_ring = ring.area / (math.pi * (1.0 - k2)) * (1.0 + k2) / 4.0 * np.eye(2)
    b = np.linalg.solve(4.0 * sigma_ring - np.outer(half, half) - 2.0 * sigma_sq
                        - 2.0 * sigma_rect, c - mid)
    return c - 4.0 * sigma_ring @ b, (q - r) - 4.0 * (sigma_sq - sigma_rect) @ b


def test_perspective_correction_equals_the_matrix_formulation() -> None:
    from zynq.ps.perspective import corrected_pad

    g = PadGeometry()
    rng = np.random.default_rng(12)
    for _ in range(200):
        side = rng.uniform(10, 90)
        angle = rng.uniform(0, 2 * math.pi)
        d = g.part_distance_sq * side * rng.uniform(0.9, 1.1)
        square = _object(int(side ** 2), 600 + rng.normal(0, 5), 350 + rng.normal(0, 5),
                         int(side), int(side))
        rect = _object(int(g.rect_area_sq * side ** 2), square.cx - d * math.cos(angle),
                       square.cy - d * math.sin(angle), int(side), int(side))
        ring = _object(int(8 * side ** 2 * rng.uniform(0.9, 1.1)),
                       (square.cx + rect.cx) / 2 + rng.normal(0, 2),
                       (square.cy + rect.cy) / 2 + rng.normal(0, 2), int(4 * side), int(4 * side))
        centre, heading = corrected_pad(square, rect, ring, g)
        want_centre, want_heading = _corrected_pad_with_matrices(square, rect, ring, g)
        np.testing.assert_allclose(centre, want_centre, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(heading, want_heading, rtol=1e-12, atol=1e-9)
