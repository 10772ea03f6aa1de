"""The pad's parameters, its expected sizes, and its printable files at true scale."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image

from companion.cli import main
from sitl.camera import CameraParams
from sitl.marker import MarkerParams, coverage, expected_sizes_px, marker_image


def test_defaults_reproduce_the_reference_proportions() -> None:
    m = MarkerParams()
    assert m.ring_inner_radius_m == 0.70
    assert m.ring_outer_diameter_m == pytest.approx(1096.67 / 640)
    assert m.square_side_m == pytest.approx(m.ring_outer_diameter_m / 5)
    assert m.rect_length_m / m.rect_width_m == pytest.approx(2.5)
    assert m.rect_length_m > m.square_side_m
    # Centre = midpoint of the centroids; heading = rectangle -> square = +x.
    (sx, sy), (rx, ry) = m.square_centroid_m, m.rect_centroid_m
    assert ((sx + rx) / 2, (sy + ry) / 2) == (0.0, 0.0)
    assert sx > rx


@pytest.mark.parametrize("bad", [dict(ring_inner_radius_m=0.9), dict(part_offset_m=0.1),
                                 dict(part_offset_m=0.6), dict(rect_length_m=0.2),
                                 dict(sheet_side_m=1.0), dict(square_side_m=-1.0),
                                 dict(ring_inner_radius_m=math.nan)])
def test_inconsistent_geometry_is_rejected(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        MarkerParams(**bad)


@given(st.floats(min_value=0.3, max_value=120.0))
def test_expected_sizes_follow_the_reference_table(alt: float) -> None:
    ring, square = expected_sizes_px(alt)
    assert ring == min(999, round(1096.67 / alt))
    assert square == min(999, round(1096.67 / alt / 5))
    assert 0 <= square <= ring <= 999


def test_expected_sizes_scale_with_camera_and_marker() -> None:
    narrow = CameraParams(hfov_deg=60.0)
    ring, _ = expected_sizes_px(10.0, camera=narrow)
    assert ring == round(narrow.focal_px * 1096.67 / 640 / 10.0)
    assert expected_sizes_px(10.0, MarkerParams().scaled(0.5)) == (55, 11)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            expected_sizes_px(bad)


def test_raster_has_the_figures_where_the_geometry_says() -> None:
    m = MarkerParams()
    px = 0.005
    img = marker_image(m, px)
    side = img.shape[0]
    assert img.shape == (side, side) and side == round(m.sheet_side_m / px)
    ink = (255 - img.astype(float)) / 255
    # Ink area = ring annulus + square + rectangle.
    area = (math.pi * (m.ring_outer_radius_m ** 2 - m.ring_inner_radius_m ** 2)
            + m.square_side_m ** 2 + m.rect_length_m * m.rect_width_m)
    assert ink.sum() * px * px == pytest.approx(area, rel=2e-3)
    # Heading up: the square (smaller blob) is in the upper half, centred left-right.
    rows, cols = np.mgrid[0:side, 0:side]
    inner = np.hypot(rows - (side - 1) / 2, cols - (side - 1) / 2) * px < m.ring_inner_radius_m
    upper = ink * inner * (rows < side / 2)
    centroid_row = (upper * rows).sum() / upper.sum()
    assert (side / 2 - centroid_row) * px == pytest.approx(m.part_offset_m, abs=px)


def test_coverage_is_a_symmetric_one_pixel_ramp() -> None:
    sdf = np.array([-1.0, -0.5, 0.0, 0.5, 1.0])
    assert coverage(sdf, 1.0).tolist() == [1.0, 1.0, 0.5, 0.0, 0.0]


@pytest.mark.parametrize("size_m, dpi", [(1.0, 72.0), (0.5, 150.0)])
def test_png_measures_size_at_dpi(tmp_path: Path, size_m: float, dpi: float) -> None:
    out = tmp_path / "pad.png"
    assert main(["marker", "--out", str(out), "--size-m", str(size_m), "--dpi", str(dpi)]) == 0
    with Image.open(out) as img:
        recorded = img.info["dpi"]
        grey = np.asarray(img.convert("L"))
    assert recorded[0] == pytest.approx(dpi, abs=0.05)
    # The sheet is size_m at the recorded resolution, both ways.
    assert grey.shape[0] / recorded[0] * 0.0254 == pytest.approx(size_m, abs=0.0254 / dpi)
    assert grey.shape[0] == grey.shape[1]
    # The ring's outer diameter, measured across the middle row, scales with the sheet.
    row = grey[grey.shape[0] // 2] < 128
    ink_cols = np.nonzero(row)[0]
    diameter_m = (ink_cols[-1] - ink_cols[0] + 1) * 0.0254 / dpi
    expected = MarkerParams().scaled(size_m / MarkerParams().sheet_side_m).ring_outer_diameter_m
    assert diameter_m == pytest.approx(expected, abs=2 * 0.0254 / dpi)


def test_pdf_page_is_the_physical_sheet(tmp_path: Path) -> None:
    out = tmp_path / "pad.pdf"
    assert main(["marker", "--out", str(out), "--size-m", "0.8"]) == 0
    box = re.search(rb"/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", out.read_bytes())
    assert box is not None
    width_m, height_m = (float(v) / 72 * 0.0254 for v in box.groups())
    assert width_m == pytest.approx(0.8, abs=1e-4) and height_m == pytest.approx(0.8, abs=1e-4)


def test_bad_marker_requests_are_one_line_errors(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["marker", "--out", str(tmp_path / "pad.svg")]) == 2
    assert main(["marker", "--out", str(tmp_path / "pad.png"), "--size-m", "-1"]) == 2
    assert main(["marker", "--out", str(tmp_path / "pad.png"), "--dpi", "100000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("hil-landing marker:") for line in err)
