"""The fast PL path: OpenCV, vectorised NumPy and two small numba loops, bit-exact with
:mod:`zynq.pl.reference`.

Each OpenCV call was chosen because its 8-bit arithmetic equals the datapath's fixed-point
formula (checked over all 2**24 colours for the grey step and on random images for the rest
by ``tests/zynq/test_pl_stages.py``; the whole path against the reference by
``tests/zynq/test_pl_pipelines.py``): ``COLOR_BGR2GRAY`` uses the Q0.15 weights,
``GaussianBlur`` 5x5 with sigma 0 is the binomial kernel with one rounding, and
``INTER_LINEAR_EXACT`` resizing of the block grid by the block size is the Q0.8 bilinear
interpolation between block centres.

Where the datapath does work on every pixel, this path skips what cannot change the result:
the threshold is interpolated and compared only around blocks that hold one (elsewhere it is
0 and no pixel is below it), and objects are built from the rows' runs of object pixels
rather than from a label image. The two sequential steps (the block fill, merging runs) are
numba loops, compiled on first use or loaded from numba's cache: :func:`compile_kernels`.
"""

from __future__ import annotations

import cv2
import numpy as np

from zynq.pl.blocks import block_thresholds
from zynq.pl.objects import COLUMNS, canonical_table
from zynq.pl.params import PipelineParams
from zynq.pl.pipeline import PLResult, check_frame
from zynq.pl.runs import Box, find_runs, merge_runs


class FastPipeline:
    """Grey, blur, block adaptive threshold and labelling in about 2 ms per 720p frame."""

    def __init__(self, params: PipelineParams | None = None) -> None:
        self.params = params or PipelineParams()

    def binarise(self, frame: np.ndarray) -> np.ndarray:
        """The 0/1 binary image (1 = dark object pixel)."""
        return self._binarise(frame)[0]

    def run(self, frame: np.ndarray) -> PLResult:
        binary, box = self._binarise(frame)
        if box is None:  # no block holds a threshold: no object
            return PLResult(binary=binary, table=np.zeros((0, len(COLUMNS)), dtype=np.int64))
        # label() without its pass that maps nonzero values to 1: this binary is 0/1 already.
        return PLResult(binary=binary, table=canonical_table(merge_runs(*find_runs(binary, box))))

    def _binarise(self, frame: np.ndarray) -> tuple[np.ndarray, Box | None]:
        """The binary image and the pixel box outside which it is 0 (None: all 0)."""
        check_frame(frame)
        blurred = self.blurred(self.grey(frame))
        return self.threshold(blurred, self.block_grid(blurred))

    # The steps, each one pass (or less) over the frame; benchmarks/bench_detector_stages.py
    # times them one by one.

    @staticmethod
    def grey(frame: np.ndarray) -> np.ndarray:
        return frame if frame.ndim == 2 else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)

    @staticmethod
    def blurred(grey: np.ndarray) -> np.ndarray:
        return cv2.GaussianBlur(grey, (5, 5), 0, borderType=cv2.BORDER_REPLICATE)

    def block_grid(self, blurred: np.ndarray) -> np.ndarray:
        """Each block's threshold (uint8, 0 = background) from its blurred min and max."""
        height, width = blurred.shape
        rows, cols = self.params.grid_shape(height, width)
        block = self.params.block_px
        strips = blurred.reshape(rows, block, width)
        block_min = np.minimum.reduce(strips, axis=1).reshape(rows, cols, block).min(axis=2)
        block_max = np.maximum.reduce(strips, axis=1).reshape(rows, cols, block).max(axis=2)
        return block_thresholds(block_min, block_max, self.params)

    def threshold(self, blurred: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, Box | None]:
        """The binary image (blurred < interpolated threshold) and the box it may be 1 in."""
        binary = np.zeros(blurred.shape, dtype=np.uint8)
        region = _threshold_region(grid)
        if region is None:
            return binary, None
        (top, bottom), (left, right) = region
        block = self.params.block_px
        # Resizing a sub-grid by the block size gives the same weights as resizing the whole
        # grid; its margin block is 0, as the full grid is there, so the clamped edge agrees.
        threshold = cv2.resize(grid[top:bottom, left:right],
                               ((right - left) * block, (bottom - top) * block),
                               interpolation=cv2.INTER_LINEAR_EXACT)
        pixels = np.s_[top * block:bottom * block, left * block:right * block]
        np.less(blurred[pixels], threshold, out=binary[pixels].view(np.bool_))
        return binary, (left * block, top * block, (right - left) * block,
                        (bottom - top) * block)


def _threshold_region(grid: np.ndarray) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Block rows and columns (half-open) outside which every pixel's threshold is 0: the
    blocks holding a threshold and one block around them, or None if no block holds one."""
    rows = np.flatnonzero(grid.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(grid.any(axis=0))
    return ((max(int(rows[0]) - 1, 0), min(int(rows[-1]) + 2, grid.shape[0])),
            (max(int(cols[0]) - 1, 0), min(int(cols[-1]) + 2, grid.shape[1])))


def label(binary: np.ndarray, box: Box | None = None) -> np.ndarray:
    """Object table of a binary image (0 = background, any other value an object pixel;
    8-connected objects, canonical order). ``box``, if given, is an (x, y, width, height) box
    outside which ``binary`` is 0.

    Built from the rows' runs of object pixels (:mod:`zynq.pl.runs`), of which a 720p frame has
    a few thousand: OpenCV's ``connectedComponentsWithStats`` costs about 1.3 ms a frame here
    even with GRANA and 16-bit labels, the runs and their merging about 0.5 ms.
    """
    ones = np.not_equal(binary, 0).view(np.uint8)  # the runs are where neighbours differ
    return canonical_table(merge_runs(*find_runs(ones, box)))


def compile_kernels() -> None:
    """Compile the numba loops (or load them from numba's cache) now rather than on the first
    frame: compiling takes about 3 s, longer than a PC waits for the DUT's first answer.
    Once compiled in a process, a call costs about 0.1 ms."""
    frame = np.full((80, 80), 230, dtype=np.uint8)
    frame[20:60, 20:60] = 20  # a dark square: a threshold, runs, one object
    FastPipeline(PipelineParams(block_px=40)).run(frame)
