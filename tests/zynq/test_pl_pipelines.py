"""Fast path == reference model, and what the adaptive threshold does with light and contrast."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from zynq_frames import lit_frame

from zynq.pl import FastPipeline, PipelineParams, ReferencePipeline
from zynq.pl.blocks import block_thresholds
from zynq.pl.objects import AREA


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("gradient", [0.0, 0.6])
def test_fast_equals_reference_on_synthetic_frames(seed, gradient) -> None:
    frame = lit_frame(np.random.default_rng(seed), gradient=gradient, noise=2.0 + 3 * seed)
    fast, ref = FastPipeline().run(frame), ReferencePipeline().run(frame)
    assert np.array_equal(fast.binary, ref.binary)
    assert np.array_equal(fast.table, ref.table)
    assert len(ref.table) >= 3


def test_fast_equals_reference_on_grey_frames_and_other_parameters() -> None:
    frame = lit_frame(np.random.default_rng(11), gradient=0.3)[:, :, 1].copy()
    params = PipelineParams(block_px=16, min_contrast=10, fill_passes=1)
    fast, ref = FastPipeline(params).run(frame), ReferencePipeline(params).run(frame)
    assert np.array_equal(fast.binary, ref.binary)
    assert np.array_equal(fast.table, ref.table)


def test_reference_exposes_consistent_stages() -> None:
    ref = ReferencePipeline().run(lit_frame(np.random.default_rng(2)))
    assert ref.grey.shape == ref.blurred.shape == ref.threshold.shape == ref.binary.shape
    assert ref.block_threshold.shape == ref.block_min.shape == (6, 8)
    assert np.array_equal(ref.binary, (ref.blurred < ref.threshold).astype(np.uint8))
    assert np.all(ref.block_min <= ref.block_max)
    assert ref.table[:, AREA].sum() == ref.binary.sum()


def test_uniform_and_noisy_frames_have_no_objects() -> None:
    rng = np.random.default_rng(5)
    flat = np.clip(rng.normal(128, 3, (240, 320, 3)), 0, 255).astype(np.uint8)
    for pipeline in (FastPipeline(), ReferencePipeline()):
        result = pipeline.run(flat)
        assert result.binary.sum() == 0 and len(result.table) == 0


def test_dark_figures_are_found_across_a_strong_lighting_gradient() -> None:
    even = FastPipeline().run(lit_frame(np.random.default_rng(9), noise=2.0)).table
    uneven = FastPipeline().run(lit_frame(np.random.default_rng(9), gradient=0.5,
                                          noise=2.0)).table
    # The same figures, and no dark-side ground turned into an object.
    assert len(uneven) == len(even) >= 3
    assert np.allclose(uneven[:, AREA], even[:, AREA], rtol=0.1)


def test_low_contrast_blocks_inherit_then_fall_back_to_background() -> None:
    lo = np.full((5, 7), 100, np.uint8)
    hi = lo + 10
    lo[2, 1] = 20   # one block with contrast: threshold 65, dark side 20
    params = PipelineParams(min_contrast=24, fill_passes=2, threshold_fraction=128)
    thr = block_thresholds(lo, hi, params)
    assert thr[2, 1] == 65
    assert thr[1, 0] == thr[3, 2] == 65        # lighter blocks one block away inherit
    assert thr[0, 3] == thr[4, 3] == 65        # and two blocks away
    assert thr[2, 4] == 0 and thr[0, 6] == 0    # further: background
    assert np.all(block_thresholds(hi - 5, hi, params) == 0)  # no contrast anywhere


def test_contrast_must_also_be_relative_to_the_block_brightness() -> None:
    lo = np.array([[150, 20]], np.uint8)
    hi = np.array([[220, 90]], np.uint8)  # both 70 levels; 0.32 and 0.78 of their max
    thr = block_thresholds(lo, hi, PipelineParams(min_contrast=32, fill_passes=0))
    assert thr.tolist() == [[0, 20 + (70 * 96 >> 8)]]  # the default fraction 96/256


def test_dark_interior_inherits_but_darker_ground_is_background() -> None:
    lo = np.array([[20, 20, 20, 70]], np.uint8)
    hi = np.array([[150, 30, 150, 80]], np.uint8)
    # Block 1 is uniform and as dark as its neighbours' dark side: the inside of a figure.
    thr = block_thresholds(lo, hi, PipelineParams(min_contrast=24, fill_passes=3,
                                                  threshold_fraction=128))
    assert thr[0, 1] == 85
    lo2 = np.array([[20, 50, 20]], np.uint8)
    hi2 = np.array([[150, 60, 150]], np.uint8)
    # Uniform ground at 50-60, darker than the threshold 85 but far from the dark side 20.
    assert block_thresholds(lo2, hi2, PipelineParams(min_contrast=24,
                                                     threshold_fraction=128))[0, 1] == 0


@pytest.mark.parametrize("frame, message", [
    (np.zeros((240, 320), np.float32), "uint8"),
    (np.zeros((240, 320, 4), np.uint8), "shape"),
    (np.zeros((250, 320), np.uint8), "blocks"),
])
def test_bad_frames_are_rejected_with_a_clear_error(frame, message) -> None:
    for pipeline in (FastPipeline(), ReferencePipeline()):
        with pytest.raises(ValueError, match=message):
            pipeline.run(frame)


def test_bad_parameters_are_rejected() -> None:
    with pytest.raises(ValueError, match="block_px"):
        PipelineParams(block_px=1)
    with pytest.raises(ValueError, match="min_contrast"):
        PipelineParams(min_contrast=0)


def _neighbour_sum(values: np.ndarray) -> np.ndarray:
    padded = np.pad(values.astype(np.int64), 1)
    rows, cols = values.shape
    return sum(padded[dy:dy + rows, dx:dx + cols] for dy in range(3) for dx in range(3)
               if (dy, dx) != (1, 1))


def _fill_with_array_operations(lo: np.ndarray, hi: np.ndarray,
                                params: PipelineParams) -> np.ndarray:
    """The fill rule of block_thresholds' docstring, written independently as whole-grid
    array operations (each pass: neighbour counts and sums of the current sources)."""
    lo, hi = lo.astype(np.int64), hi.astype(np.int64)
    source = (hi - lo >= params.min_contrast) & (
        (hi - lo) * 256 >= params.min_relative_contrast * hi)
    thr = np.where(source, lo + (((hi - lo) * params.threshold_fraction) >> 8), 0)
    dark = np.where(source, lo, 0)
    decided = source.copy()
    for _ in range(params.fill_passes):
        count = _neighbour_sum(source)
        reach = ~decided & (count > 0)
        inherited = _neighbour_sum(np.where(source, thr, 0)) // np.maximum(count, 1)
        dark_side = _neighbour_sum(np.where(source, dark, 0)) // np.maximum(count, 1)
        inherit = reach & ((hi >= inherited) | (2 * hi < dark_side + inherited))
        thr, dark = np.where(inherit, inherited, thr), np.where(inherit, dark_side, dark)
        source, decided = source | inherit, decided | reach
    return np.where(source, thr, 0).astype(np.uint8)


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 12), st.integers(1, 12), st.integers(0, 2**32 - 1),
       st.integers(1, 80), st.integers(0, 256), st.integers(0, 255), st.integers(0, 6))
def test_block_fill_matches_the_rule_written_with_array_operations(
        rows, cols, seed, min_contrast, min_relative, fraction, passes) -> None:
    rng = np.random.default_rng(seed)
    lo = rng.integers(0, 256, (rows, cols))
    hi = np.minimum(lo + rng.integers(0, 120, (rows, cols)), 255)
    params = PipelineParams(min_contrast=min_contrast, min_relative_contrast=min_relative,
                            threshold_fraction=fraction, fill_passes=passes)
    assert np.array_equal(block_thresholds(lo.astype(np.uint8), hi.astype(np.uint8), params),
                          _fill_with_array_operations(lo, hi, params))


def _figures_in_blocks(height: int, width: int, block: int, blocks: list[tuple[int, int]],
                       seed: int) -> np.ndarray:
    """A light noisy grey frame with a dark blob inside each listed (row, col) block."""
    rng = np.random.default_rng(seed)
    frame = np.clip(rng.normal(200, 4, (height, width)), 0, 255).astype(np.uint8)
    for row, col in blocks:
        top, left = row * block, col * block
        frame[top + block // 4:top + 3 * block // 4, left + block // 4:left + 3 * block // 4] = 30
    return frame


@pytest.mark.parametrize("case", [
    dict(shape=(120, 160), block=40, blocks=[(0, 0)]),                 # a corner only
    dict(shape=(120, 160), block=40, blocks=[(2, 3), (0, 3)]),         # the far edge only
    dict(shape=(120, 160), block=40, blocks=[(1, 0), (1, 3)], passes=0),
    dict(shape=(40, 40), block=40, blocks=[(0, 0)]),                   # a single block
    dict(shape=(42, 63), block=7, blocks=[(0, 8), (5, 0), (2, 4)]),    # odd block size
    dict(shape=(255, 510), block=255, blocks=[(0, 1)]),                # the largest block
])
def test_fast_equals_reference_where_thresholds_sit_at_the_grid_edges(case) -> None:
    """The fast path interpolates only around blocks holding a threshold: check the clamped
    grid edges, a single block, no fill passes and other block sizes against the reference."""
    height, width = case["shape"]
    frame = _figures_in_blocks(height, width, case["block"], case["blocks"], seed=len(str(case)))
    params = PipelineParams(block_px=case["block"], fill_passes=case.get("passes", 3))
    fast, ref = FastPipeline(params).run(frame), ReferencePipeline(params).run(frame)
    assert ref.binary.any()
    assert np.array_equal(fast.binary, ref.binary)
    assert np.array_equal(fast.table, ref.table)
