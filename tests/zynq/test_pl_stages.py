"""Each fast-path OpenCV call computes exactly the reference model's fixed-point stage."""

import cv2
import numpy as np
import pytest

from zynq.pl.blocks import interpolation_taps
from zynq.pl.reference import blur_of, grey_of, interpolate


def test_grey_matches_opencv_for_every_colour() -> None:
    codes = np.arange(1 << 24, dtype=np.uint32).reshape(256, 256, 256)
    for chunk in np.array_split(codes, 8):
        bgr = np.stack([chunk & 255, (chunk >> 8) & 255, chunk >> 16], axis=-1).astype(np.uint8)
        bgr = bgr.reshape(-1, 256 * 256, 3)
        assert np.array_equal(grey_of(bgr), cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))


def test_grey_keeps_black_white_and_grey_frames() -> None:
    assert grey_of(np.zeros((2, 2, 3), np.uint8)).max() == 0
    assert grey_of(np.full((2, 2, 3), 255, np.uint8)).min() == 255
    grey = np.arange(12, dtype=np.uint8).reshape(3, 4)
    assert np.array_equal(grey_of(grey), grey)


@pytest.mark.parametrize("shape", [(240, 320), (7, 5), (720, 1280)])
def test_blur_matches_opencv_binomial_with_replicated_border(shape) -> None:
    rng = np.random.default_rng(7)
    grey = rng.integers(0, 256, shape, dtype=np.uint8)
    expected = cv2.GaussianBlur(grey, (5, 5), 0, borderType=cv2.BORDER_REPLICATE)
    assert np.array_equal(blur_of(grey), expected)


def test_blur_of_a_constant_is_the_constant() -> None:
    assert np.all(blur_of(np.full((9, 9), 77, np.uint8)) == 77)


@pytest.mark.parametrize("block", [16, 32, 40, 80])
def test_interpolation_matches_opencv_exact_resize(block) -> None:
    rng = np.random.default_rng(block)
    rows, cols = 720 // block if 720 % block == 0 else 6, 1280 // block
    grid = rng.integers(0, 256, (rows, cols), dtype=np.uint8)
    height, width = rows * block, cols * block
    expected = cv2.resize(grid, (width, height), interpolation=cv2.INTER_LINEAR_EXACT)
    assert np.array_equal(interpolate(grid, height, width, block), expected)


def test_interpolation_hits_block_centres_and_stays_between_neighbours() -> None:
    grid = np.array([[0, 200], [100, 40]], np.uint8)
    thr = interpolate(grid, 80, 80, 40)
    # Centres of even-sized blocks fall between pixels: the four pixels around one centre
    # straddle it, and everything outside the outer centres is clamped to the outer block.
    assert thr[0, 0] == 0 and thr[0, 79] == 200 and thr[79, 0] == 100 and thr[79, 79] == 40
    assert thr.min() >= 0 and thr.max() <= 200
    row = thr[0].astype(int)
    assert np.all(np.diff(row) >= 0)


def test_taps_weights_are_q08_fractions_between_centres() -> None:
    first, second, weight = interpolation_taps(80, 40)
    assert first.min() == 0 and second.max() == 1
    assert weight.min() >= 0 and weight.max() <= 256
    inner = slice(20, 60)  # between the two centres (19.5 and 59.5)
    assert np.all(np.diff(weight[inner]) > 0)
    assert weight[20] == round(0.5 / 40 * 256) and weight[59] == round(39.5 / 40 * 256)
