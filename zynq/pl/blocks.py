"""Block-level threshold logic and the bilinear tap tables, shared by the fast and reference paths.

Both work on the tiny block grid (32x18 at 720p) or on one image axis, so there is nothing a
streaming datapath would compute differently; the per-pixel work is done by each path itself.
"""

from __future__ import annotations

import numpy as np

from zynq.pl.params import WEIGHT_BITS, PipelineParams


def block_thresholds(block_min: np.ndarray, block_max: np.ndarray,
                     params: PipelineParams) -> np.ndarray:
    """One uint8 threshold per block from its blurred min and max.

    A block with contrast (max - min >= min_contrast) takes the mid-range ``(min + max) >> 1``.
    A low-contrast block inherits, pass by pass, the floor mean of its 8-neighbours that already
    have a threshold, for up to ``fill_passes`` passes; what is still unset is background (0).
    """
    lo = block_min.astype(np.int32)
    hi = block_max.astype(np.int32)
    thr = np.where(hi - lo >= params.min_contrast, (lo + hi) >> 1, 0)
    known = hi - lo >= params.min_contrast
    rows, cols = thr.shape
    for _ in range(params.fill_passes):
        if known.all() or not known.any():
            break
        padded_thr = np.pad(np.where(known, thr, 0), 1)
        padded_known = np.pad(known.astype(np.int32), 1)
        total = np.zeros_like(thr)
        count = np.zeros_like(thr)
        for dy in (0, 1, 2):
            for dx in (0, 1, 2):
                if dy == 1 and dx == 1:
                    continue
                total += padded_thr[dy:dy + rows, dx:dx + cols]
                count += padded_known[dy:dy + rows, dx:dx + cols]
        fill = ~known & (count > 0)
        thr = np.where(fill, total // np.maximum(count, 1), thr)
        known = known | fill
    return thr.astype(np.uint8)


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
