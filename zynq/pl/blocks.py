"""Block-level threshold logic and the bilinear tap tables, shared by the fast and reference paths.

Both work on the tiny block grid (32x18 at 720p) or on one image axis, so there is nothing a
streaming datapath would compute differently; the per-pixel work is done by each path itself.
The one primitive that differs is the 8-neighbour sum: integer adds in the reference, an OpenCV
box filter in the fast path (tests check they agree).
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

from zynq.pl.params import WEIGHT_BITS, PipelineParams


NeighbourSum = Callable[[np.ndarray], np.ndarray]


def neighbour_sum_int(values: np.ndarray) -> np.ndarray:
    """Sum over each block's 8 neighbours (outside the grid counts 0): integer adds only."""
    rows, cols = values.shape
    padded = np.pad(values.astype(np.int32), 1)
    total = np.zeros((rows, cols), dtype=np.int32)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            if dy != 1 or dx != 1:
                total += padded[dy:dy + rows, dx:dx + cols]
    return total


def neighbour_sum_fast(values: np.ndarray) -> np.ndarray:
    """The same sum with one OpenCV box filter (float32 is exact: sums stay below 2**24)."""
    as_float = values.astype(np.float32)
    box = cv2.boxFilter(as_float, -1, (3, 3), normalize=False, borderType=cv2.BORDER_CONSTANT)
    return np.rint(box - as_float).astype(np.int32)


def block_thresholds(block_min: np.ndarray, block_max: np.ndarray, params: PipelineParams,
                     neighbour_sum: NeighbourSum = neighbour_sum_int) -> np.ndarray:
    """One uint8 threshold per block from its blurred min and max.

    A block with contrast (``max - min >= min_contrast`` and
    ``(max - min) * 256 >= min_relative_contrast * max``) takes
    ``min + ((max - min) * threshold_fraction >> 8)``. A low-contrast block is decided pass by
    pass from the blocks around it that already hold a threshold (``t`` = floor mean of their
    thresholds, ``d`` = of their dark levels): if it reaches ``t`` (``max >= t``: lighter, or a
    sliver of an edge) or stays nearer their dark side than ``t`` (``2 max < d + t``: the inside
    of a large figure) it inherits ``t`` and becomes a source for the next pass; otherwise (a
    uniform block darker than the threshold but not figure-dark: ground in shadow or under
    uneven light) it is background. Blocks still undecided after ``fill_passes`` passes are
    background too. Background = 0: no pixel is below it, nor below any blend of zeros.
    """
    lo = block_min.astype(np.int32)
    hi = block_max.astype(np.int32)
    source = ((hi - lo >= params.min_contrast)
              & ((hi - lo) * 256 >= params.min_relative_contrast * hi))
    thr = np.where(source, lo + (((hi - lo) * params.threshold_fraction) >> 8), 0)
    dark = np.where(source, lo, 0)
    decided = source.copy()
    for _ in range(params.fill_passes):
        if decided.all() or not source.any():
            break
        count = neighbour_sum(source)
        reach = ~decided & (count > 0)
        if not reach.any():
            break
        inherited = neighbour_sum(np.where(source, thr, 0)) // np.maximum(count, 1)
        dark_side = neighbour_sum(np.where(source, dark, 0)) // np.maximum(count, 1)
        inherit = reach & ((hi >= inherited) | (2 * hi < dark_side + inherited))
        thr = np.where(inherit, inherited, thr)
        dark = np.where(inherit, dark_side, dark)
        source |= inherit
        decided |= reach
    return np.where(source, thr, 0).astype(np.uint8)


def interpolation_taps(length: int, block_px: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each pixel along an axis: the two block indices and the Q0.8 weight of the second.

    Block centres sit at ``block_px * i + (block_px - 1) / 2``; a pixel's position between
    centres is ``(2p + 1 - block_px) / (2 block_px)`` blocks; the weight is its fraction rounded
    (ties up) to ``WEIGHT_BITS`` bits. Outside the outer centres both taps are the outer block.
    """
    blocks = length // block_px
    num = 2 * np.arange(length, dtype=np.int64) + 1 - block_px
    first = np.floor_divide(num, 2 * block_px)
    frac = num - first * 2 * block_px
    weight = (frac * (1 << WEIGHT_BITS) + block_px) // (2 * block_px)
    second = np.clip(first + 1, 0, blocks - 1)
    first = np.clip(first, 0, blocks - 1)
    return first, second, weight
