"""Block-level threshold logic and the bilinear tap tables, shared by the fast and reference paths.

Both work on the tiny block grid (32x18 at 720p) or on one image axis, so there is nothing a
streaming datapath would compute differently; the per-pixel work is done by each path itself.
The threshold fill is a loop over blocks, as the PL's block logic steps through them, compiled
with numba: written with array operations it took 0.1-0.3 ms a frame in NumPy call overhead.
"""

from __future__ import annotations

import numba
import numpy as np

from zynq.pl.params import WEIGHT_BITS, PipelineParams


def block_thresholds(block_min: np.ndarray, block_max: np.ndarray,
                     params: PipelineParams) -> np.ndarray:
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
    return _block_thresholds(block_min.astype(np.int64), block_max.astype(np.int64),
                             params.min_contrast, params.min_relative_contrast,
                             params.threshold_fraction, params.fill_passes)


@numba.njit(cache=True, nogil=True)
def _block_thresholds(lo: np.ndarray, hi: np.ndarray, min_contrast: int, min_relative: int,
                      fraction: int, passes: int) -> np.ndarray:
    rows, cols = lo.shape
    thr = np.zeros((rows, cols), dtype=np.int64)
    dark = np.zeros((rows, cols), dtype=np.int64)
    source = np.zeros((rows, cols), dtype=np.bool_)
    for r in range(rows):
        for c in range(cols):
            span = hi[r, c] - lo[r, c]
            if span >= min_contrast and span * 256 >= min_relative * hi[r, c]:
                source[r, c] = True
                thr[r, c] = lo[r, c] + ((span * fraction) >> 8)
                dark[r, c] = lo[r, c]
    decided = source.copy()
    for _ in range(passes):
        # Every block of a pass sees the sources as they were before it.
        was_source, was_thr, was_dark = source.copy(), thr.copy(), dark.copy()
        reached = False
        for r in range(rows):
            for c in range(cols):
                if decided[r, c]:
                    continue
                count = thr_sum = dark_sum = 0  # over the 8 neighbours (this block is no source)
                for nr in range(max(r - 1, 0), min(r + 2, rows)):
                    for nc in range(max(c - 1, 0), min(c + 2, cols)):
                        if was_source[nr, nc]:
                            count += 1
                            thr_sum += was_thr[nr, nc]
                            dark_sum += was_dark[nr, nc]
                if count == 0:
                    continue
                reached = True
                decided[r, c] = True
                inherited, dark_side = thr_sum // count, dark_sum // count
                if hi[r, c] >= inherited or 2 * hi[r, c] < dark_side + inherited:
                    thr[r, c], dark[r, c], source[r, c] = inherited, dark_side, True
        if not reached:
            break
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
