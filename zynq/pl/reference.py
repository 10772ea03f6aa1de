"""The bit-exact integer model of the PL datapath, every intermediate image kept for test benches.

Per-pixel stages are written as whole-image integer NumPy expressions: each output pixel is the
same function of its neighbourhood that the streaming hardware (line buffers, adders, shifts)
computes, so the values are those of the RTL. The block thresholds of a frame are applied to
the same frame: the model stands for a datapath that buffers the frame (e.g. VDMA to DDR)
between the statistics pass and the threshold pass. Labelling is a true single-pass raster
labeller (:mod:`zynq.pl.labeller`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zynq.pl.blocks import block_thresholds, interpolation_taps
from zynq.pl.labeller import RunLabeller
from zynq.pl.params import (GAUSS_SHIFT, GAUSS_TAPS, GREY_SHIFT, GREY_WEIGHTS_BGR, WEIGHT_BITS,
                            PipelineParams)
from zynq.pl.pipeline import PLResult, check_frame


@dataclass(frozen=True, slots=True)
class ReferenceStages(PLResult):
    """Every stage of one frame. Images are (H, W); grids are (H/block, W/block)."""

    grey: np.ndarray             # uint8
    blurred: np.ndarray          # uint8
    block_min: np.ndarray        # uint8 grid
    block_max: np.ndarray        # uint8 grid
    block_threshold: np.ndarray  # uint8 grid
    threshold: np.ndarray        # uint8, per-pixel interpolated threshold
    labels: np.ndarray           # uint32, provisional label the labeller wrote per pixel


def grey_of(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 2:
        return frame.copy()
    bgr = frame.astype(np.int64)
    acc = sum(w * bgr[..., i] for i, w in enumerate(GREY_WEIGHTS_BGR))
    return ((acc + (1 << (GREY_SHIFT - 1))) >> GREY_SHIFT).astype(np.uint8)


def blur_of(grey: np.ndarray) -> np.ndarray:
    """5x5 binomial low-pass, border replicated: horizontal then vertical taps, one rounding."""
    height, width = grey.shape
    half = len(GAUSS_TAPS) // 2
    padded = np.pad(grey.astype(np.int64), half, mode="edge")
    rows = sum(k * padded[:, i:i + width] for i, k in enumerate(GAUSS_TAPS))
    acc = sum(k * rows[i:i + height, :] for i, k in enumerate(GAUSS_TAPS))
    return ((acc + (1 << (GAUSS_SHIFT - 1))) >> GAUSS_SHIFT).astype(np.uint8)


def interpolate(grid: np.ndarray, height: int, width: int, block_px: int) -> np.ndarray:
    """Per-pixel threshold: Q0.8 bilinear weights between block centres, one rounding."""
    x0, x1, wx = interpolation_taps(width, block_px)
    y0, y1, wy = interpolation_taps(height, block_px)
    one = 1 << WEIGHT_BITS
    g = grid.astype(np.int64)
    across = g[:, x0] * (one - wx) + g[:, x1] * wx
    acc = across[y0, :] * (one - wy)[:, None] + across[y1, :] * wy[:, None]
    return ((acc + (1 << (2 * WEIGHT_BITS - 1))) >> (2 * WEIGHT_BITS)).astype(np.uint8)


class ReferencePipeline:
    """Slower (about 10 frames/s at 720p here) but every value is the hardware's."""

    def __init__(self, params: PipelineParams | None = None) -> None:
        self.params = params or PipelineParams()

    def run(self, frame: np.ndarray) -> ReferenceStages:
        check_frame(frame)
        height, width = frame.shape[:2]
        rows, cols = self.params.grid_shape(height, width)
        block = self.params.block_px
        grey = grey_of(frame)
        blurred = blur_of(grey)
        tiles = blurred.reshape(rows, block, cols, block)
        block_min = tiles.min(axis=(1, 3))
        block_max = tiles.max(axis=(1, 3))
        grid = block_thresholds(block_min, block_max, self.params)
        threshold = interpolate(grid, height, width, block)
        binary = (blurred < threshold).astype(np.uint8)
        labeller = RunLabeller(binary)
        table = labeller.run()
        return ReferenceStages(binary=binary, table=table, grey=grey, blurred=blurred,
                               block_min=block_min, block_max=block_max,
                               block_threshold=grid, threshold=threshold,
                               labels=labeller.labels)
