"""The DUT's detector: PL pipeline, then the PS classification, as one :class:`PadDetector`."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from zynq.measurement import PadMeasurement
from zynq.pl.fast import FastPipeline
from zynq.pl.pipeline import Pipeline, PLResult
from zynq.ps.classify import PadClassifier, PadMatch
from zynq.ps.geometry import PadGeometry

logger = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class Detection:
    """Everything one frame gave: the PL output and the chosen figures (None: no pad)."""

    pl: PLResult
    match: PadMatch | None
    ring_px: int
    square_px: int

    @property
    def measurement(self) -> PadMeasurement | None:
        if self.match is None:
            return None
        return PadMeasurement(self.match.x_px, self.match.y_px, self.match.theta_rad)


class MarkerDetector:
    """Satisfies :class:`zynq.measurement.PadDetector`; the fast PL path unless told otherwise."""

    def __init__(self, pipeline: Pipeline | None = None,
                 geometry: PadGeometry | None = None) -> None:
        self.pipeline = pipeline or FastPipeline()
        self.classifier = PadClassifier(geometry)

    def detect(self, frame: np.ndarray, ring_px: int, square_px: int) -> Detection:
        pl = self.pipeline.run(frame)
        height, width = frame.shape[:2]
        match = self.classifier.match(pl.table, ring_px, square_px, (width, height))
        logger.log(5, "%d objects, pad %s", len(pl.table), "found" if match else "not found")
        return Detection(pl, match, ring_px, square_px)

    def measure(self, frame: np.ndarray, ring_px: int, square_px: int) -> PadMeasurement | None:
        return self.detect(frame, ring_px, square_px).measurement
