"""The fast PL path: OpenCV and vectorised NumPy, bit-exact with :mod:`zynq.pl.reference`.

Each OpenCV call was chosen because its 8-bit arithmetic equals the datapath's fixed-point
formula (checked over all 2**24 colours for the grey step and on random images for the rest
by ``tests/zynq/test_pl_equivalence.py``): ``COLOR_BGR2GRAY`` uses the Q0.15 weights,
``GaussianBlur`` 5x5 with sigma 0 is the binomial kernel with one rounding, and
``INTER_LINEAR_EXACT`` resizing of the block grid by the block size is the Q0.8 bilinear
interpolation between block centres.
"""

from __future__ import annotations

import cv2
import numpy as np

from zynq.pl.blocks import block_thresholds, neighbour_sum_fast
from zynq.pl.objects import COLUMNS, canonical_table
from zynq.pl.params import PipelineParams
from zynq.pl.pipeline import PLResult, check_frame


class FastPipeline:
    """Grey, blur, block adaptive threshold and labelling in about 2-3 ms per 720p frame."""

    def __init__(self, params: PipelineParams | None = None) -> None:
        self.params = params or PipelineParams()

    def binarise(self, frame: np.ndarray) -> np.ndarray:
        """The 0/1 binary image (1 = dark object pixel)."""
        check_frame(frame)
        height, width = frame.shape[:2]
        rows, cols = self.params.grid_shape(height, width)
        block = self.params.block_px
        grey = frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        blurred = cv2.GaussianBlur(grey, (5, 5), 0, borderType=cv2.BORDER_REPLICATE)
        strips = blurred.reshape(rows, block, width)
        block_min = np.minimum.reduce(strips, axis=1).reshape(rows, cols, block).min(axis=2)
        block_max = np.maximum.reduce(strips, axis=1).reshape(rows, cols, block).max(axis=2)
        grid = block_thresholds(block_min, block_max, self.params, neighbour_sum_fast)
        threshold = cv2.resize(grid, (width, height), interpolation=cv2.INTER_LINEAR_EXACT)
        binary = cv2.compare(blurred, threshold, cv2.CMP_LT)
        return np.right_shift(binary, 7, out=binary)

    def run(self, frame: np.ndarray) -> PLResult:
        binary = self.binarise(frame)
        return PLResult(binary=binary, table=label(binary))


def label(binary: np.ndarray) -> np.ndarray:
    """Object table of a binary image, labelled with OpenCV's GRANA (8-connected).

    Only the bounding box of the object pixels is labelled: OpenCV's cost is per pixel even on
    background (about 1.3 ms for an empty 720p frame), and the pad rarely fills the frame.
    """
    left0, top0, width, height = cv2.boundingRect(binary)
    if width == 0:
        return np.zeros((0, len(COLUMNS)), dtype=np.int64)
    crop = binary[top0:top0 + height, left0:left0 + width]
    try:  # 16-bit labels: about 15 % faster here; OpenCV refuses if they would overflow
        count, _, stats, centroids = cv2.connectedComponentsWithStatsWithAlgorithm(
            crop, 8, cv2.CV_16U, cv2.CCL_GRANA)
    except cv2.error:
        count, _, stats, centroids = cv2.connectedComponentsWithStatsWithAlgorithm(
            crop, 8, cv2.CV_32S, cv2.CCL_GRANA)
    stats = stats[1:count].astype(np.int64)
    area = stats[:, cv2.CC_STAT_AREA]
    left = stats[:, cv2.CC_STAT_LEFT] + left0
    top = stats[:, cv2.CC_STAT_TOP] + top0
    # OpenCV divides exact integer sums by the area in double, so the product rounds back.
    sums = np.rint(centroids[1:count] * area[:, None]).astype(np.int64)
    table = np.column_stack((area, sums[:, 0] + left0 * area, sums[:, 1] + top0 * area, left, top,
                             left + stats[:, cv2.CC_STAT_WIDTH] - 1,
                             top + stats[:, cv2.CC_STAT_HEIGHT] - 1))
    return canonical_table(table)
