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
