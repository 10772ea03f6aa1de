"""A single-pass, raster-order connected-component labeller, as an FPGA implements it.

The binary image arrives row by row. A run-length encoder turns each row into runs of object
pixels; each run is compared with the runs of the row above (8-connectivity: overlapping or
touching diagonally), takes the smallest root label among them or a new label, and records
merges in an equivalence table. Statistics (area, coordinate sums, bounding box) accumulate per
label and are folded into the surviving root when two labels merge, so the object list is
complete when the last row has passed; no second pass over the image is needed.
"""

from __future__ import annotations

import numpy as np

from zynq.pl.objects import AREA, SUM_X, SUM_Y, X_MAX, X_MIN, Y_MAX, Y_MIN, canonical_table


class RunLabeller:
    """Labels one binary image; ``labels`` holds the provisional label written for each pixel."""

    def __init__(self, binary: np.ndarray) -> None:
        self.binary = binary
        self.labels = np.zeros(binary.shape, dtype=np.uint32)
        self.parent: list[int] = [0]  # the equivalence table; label 0 is background
        self.stats: list[list[int]] = [[0] * 7]

    def _root(self, label: int) -> int:
        while self.parent[label] != label:
            self.parent[label] = self.parent[self.parent[label]]
            label = self.parent[label]
        return label

    def _merge(self, keep: int, drop: int) -> None:
        self.parent[drop] = keep
        mine, other = self.stats[keep], self.stats[drop]
        for col in (AREA, SUM_X, SUM_Y):
            mine[col] += other[col]
        for col in (X_MIN, Y_MIN):
            mine[col] = min(mine[col], other[col])
        for col in (X_MAX, Y_MAX):
            mine[col] = max(mine[col], other[col])

    def run(self) -> np.ndarray:
        """Label the whole image; return the object table in canonical order."""
        height = self.binary.shape[0]
        padded = np.zeros((height, self.binary.shape[1] + 2), dtype=np.int8)
        padded[:, 1:-1] = self.binary != 0
        edges = np.diff(padded, axis=1)
        start_y, start_x = np.nonzero(edges == 1)
        _, end_x = np.nonzero(edges == -1)
        bounds = np.searchsorted(start_y, np.arange(height + 1))
        above: list[tuple[int, int, int]] = []
        for y in range(height):
            lo, hi = bounds[y], bounds[y + 1]
            above = self._row(y, start_x[lo:hi].tolist(), (end_x[lo:hi] - 1).tolist(), above)
        roots = [label for label in range(1, len(self.parent)) if self.parent[label] == label]
        return canonical_table(np.array([self.stats[r] for r in roots], dtype=np.int64))

    def _row(self, y: int, starts: list[int], ends: list[int],
             above: list[tuple[int, int, int]]) -> list[tuple[int, int, int]]:
        runs = []
        j = 0
        for start, end in zip(starts, ends):
            while j < len(above) and above[j][1] < start - 1:
                j += 1
            label = 0
            k = j
            while k < len(above) and above[k][0] <= end + 1:
                root = self._root(above[k][2])
                if label == 0:
                    label = root
                elif root != label:
                    keep, drop = min(root, label), max(root, label)
                    self._merge(keep, drop)
                    label = keep
                k += 1
            if label == 0:
                label = len(self.parent)
                self.parent.append(label)
                self.stats.append([0, 0, 0, start, y, end, y])
            self._add_run(label, y, start, end)
            self.labels[y, start:end + 1] = label
            runs.append((start, end, label))
        return runs

    def _add_run(self, label: int, y: int, start: int, end: int) -> None:
        s = self.stats[label]
        length = end - start + 1
        s[AREA] += length
        s[SUM_X] += (start + end) * length // 2
        s[SUM_Y] += y * length
        s[X_MIN] = min(s[X_MIN], start)
        s[X_MAX] = max(s[X_MAX], end)
        s[Y_MAX] = max(s[Y_MAX], y)
