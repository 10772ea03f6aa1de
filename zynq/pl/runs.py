"""Labelling by runs for the fast path: OpenCV finds the runs, a compiled loop merges them.

Finding the runs of object pixels is per-pixel and vectorises (one OpenCV compare and
``findNonZero``); merging runs into objects is sequential, since each run joins the runs it
touches in the row above, and a 720p frame has only a few thousand runs. That loop is compiled
with numba: it does what the reference labeller (:mod:`zynq.pl.labeller`) does, with a
union-find over run indices instead of a label image, and costs about 0.1 ms a frame.
"""

from __future__ import annotations

import cv2
import numba
import numpy as np

from zynq.pl.objects import AREA, COLUMNS, SUM_X, SUM_Y, X_MAX, X_MIN, Y_MAX, Y_MIN


Box = tuple[int, int, int, int]
"""x, y, width, height in pixels, as ``cv2.boundingRect`` gives them."""


def find_runs(binary: np.ndarray,
              box: Box | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row, first and last column of every run of 1s in a 0/1 image, in raster order (int64).

    ``box``: where to look, if ``binary`` is known to be 0 outside it (default: the bounding
    box of its nonzero pixels, which costs a pass over the image).
    """
    empty = np.zeros(0, dtype=np.int64)
    left, top, width, height = cv2.boundingRect(binary) if box is None else box
    if width == 0 or height == 0:
        return empty, empty, empty
    if left > 0 and left + width < binary.shape[1]:
        padded = binary[top:top + height, left - 1:left + width + 1]  # 0 beside the box
    else:
        padded = cv2.copyMakeBorder(binary[top:top + height, left:left + width], 0, 0, 1, 1,
                                    cv2.BORDER_CONSTANT, value=0)
    # An edge at column j: the pixel there differs from the one before; a row's edges alternate
    # first pixel of a run, pixel after its last.
    edges = cv2.findNonZero(cv2.compare(padded[:, 1:], padded[:, :-1], cv2.CMP_NE))
    if edges is None:  # no object pixel in the box
        return empty, empty, empty
    edges = edges.reshape(-1, 2).astype(np.int64) + (left, top)
    return (np.ascontiguousarray(edges[0::2, 1]), np.ascontiguousarray(edges[0::2, 0]),
            np.ascontiguousarray(edges[1::2, 0] - 1))


def merge_runs(row: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    """The object table (columns of :data:`zynq.pl.objects.COLUMNS`, in order of each object's
    first run) of the 8-connected objects that runs in raster order form."""
    if row.size == 0:
        return np.zeros((0, len(COLUMNS)), dtype=np.int64)
    return _merge_runs(row, first, last)


@numba.njit(cache=True, nogil=True)
def _root(parent: np.ndarray, run: int) -> int:
    while parent[run] != run:
        parent[run] = parent[parent[run]]  # path halving keeps the trees flat
        run = parent[run]
    return run


@numba.njit(cache=True, nogil=True)
def _merge_runs(row: np.ndarray, first: np.ndarray, last: np.ndarray) -> np.ndarray:
    runs = row.shape[0]
    parent = np.arange(runs)
    # Set at each row's first run: the row above's runs are above_start..above_end - 1, this
    # row's start at row_start, and candidate is the first run above that may still touch.
    above_start = above_end = row_start = candidate = 0
    for run in range(runs):
        if run == 0 or row[run] != row[run - 1]:
            if run > 0 and row[run] == row[run - 1] + 1:
                above_start, above_end = row_start, run
            else:
                above_start, above_end = run, run
            row_start = run
            candidate = above_start
        # 8-connected: a run above touches this one if it reaches one column past either end
        while candidate < above_end and last[candidate] < first[run] - 1:
            candidate += 1
        other = candidate
        while other < above_end and first[other] <= last[run] + 1:
            a, b = _root(parent, run), _root(parent, other)
            if a != b:
                parent[max(a, b)] = min(a, b)
            other += 1
        if other > candidate:
            candidate = other - 1  # the last run touched may touch the next run too
    table = np.zeros((runs, len(COLUMNS)), dtype=np.int64)
    slot = np.full(runs, -1, dtype=np.int64)
    objects = 0
    for run in range(runs):
        root = _root(parent, run)
        if slot[root] < 0:
            slot[root] = objects
            table[objects, X_MIN], table[objects, Y_MIN] = first[run], row[run]
            table[objects, X_MAX] = last[run]
            objects += 1
        obj = slot[root]
        length = last[run] - first[run] + 1
        table[obj, AREA] += length
        table[obj, SUM_X] += (first[run] + last[run]) * length // 2
        table[obj, SUM_Y] += row[run] * length
        table[obj, X_MIN] = min(table[obj, X_MIN], first[run])
        table[obj, X_MAX] = max(table[obj, X_MAX], last[run])
        table[obj, Y_MAX] = row[run]  # raster order: the last run is the bottom row
    return table[:objects]
