"""The interface both PL implementations share: a frame in, the binary image and objects out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from zynq.pl.objects import PLObject, objects_from_table


@dataclass(frozen=True, slots=True)
class PLResult:
    """``binary``: uint8, 1 where a pixel is dark (object), 0 elsewhere. ``table``: the objects
    as an ``(n, 7)`` int64 table in canonical order (see :mod:`zynq.pl.objects`)."""

    binary: np.ndarray
    table: np.ndarray

    def objects(self) -> tuple[PLObject, ...]:
        return objects_from_table(self.table)


class Pipeline(Protocol):
    def run(self, frame: np.ndarray) -> PLResult:
        """Process one BGR or grey uint8 frame."""
        ...


def check_frame(frame: np.ndarray) -> None:
    """ValueError unless ``frame`` is a uint8 grey (H, W) or BGR (H, W, 3) image."""
    if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
        raise ValueError("frame must be a uint8 numpy array")
    if frame.ndim == 2 or (frame.ndim == 3 and frame.shape[2] == 3):
        return
    raise ValueError(f"frame must be grey (H, W) or BGR (H, W, 3), got shape {frame.shape}")
