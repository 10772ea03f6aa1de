"""Connected components as the PL hands them to the PS: integer sums, so both paths agree exactly.

The object list travels as an ``(n, 7)`` int64 table with the columns of :data:`COLUMNS`, in
canonical order (top row, then left column, then the rest of the row as a tie-break), so two
implementations that find the same objects produce equal tables. :class:`PLObject` is one row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COLUMNS = ("area", "sum_x", "sum_y", "x_min", "y_min", "x_max", "y_max")
AREA, SUM_X, SUM_Y, X_MIN, Y_MIN, X_MAX, Y_MAX = range(len(COLUMNS))
# Sort keys, primary first.
_ORDER = (Y_MIN, X_MIN, Y_MAX, X_MAX, AREA, SUM_X, SUM_Y)


@dataclass(frozen=True, slots=True)
class PLObject:
    """An 8-connected dark object: pixel count, coordinate sums and inclusive bounding box."""

    area: int
    sum_x: int
    sum_y: int
    x_min: int
    y_min: int
    x_max: int
    y_max: int

    @property
    def cx(self) -> float:
        return self.sum_x / self.area

    @property
    def cy(self) -> float:
        return self.sum_y / self.area

    @property
    def width(self) -> int:
        return self.x_max - self.x_min + 1

    @property
    def height(self) -> int:
        return self.y_max - self.y_min + 1


def canonical_table(table: np.ndarray) -> np.ndarray:
    """The rows of an object table in canonical order (a new int64 array)."""
    table = np.asarray(table, dtype=np.int64).reshape(-1, len(COLUMNS))
    order = np.lexsort(tuple(table[:, col] for col in reversed(_ORDER)))
    return table[order]


def objects_from_table(table: np.ndarray) -> tuple[PLObject, ...]:
    return tuple(PLObject(*row) for row in np.asarray(table).tolist())  # Python ints
