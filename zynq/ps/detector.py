"""The DUT's detector: PL pipeline, then the PS classification, as one :class:`PadDetector`.

The full pad (square + rectangle, with or without the ring) is tried first. Below about 1.75 m
the rectangle leaves the image; the square alone then gives the pad (:mod:`zynq.ps.square`),
but only while a recent heading is known to resolve its 90-degree symmetry: the detector keeps
the last reported heading (full pad or square-only), forgets it after ``max_gap_frames`` frames
without the pad, and :meth:`MarkerDetector.reset` (the firmware calls it on ``T111``) clears it.
Once that heading has held for a while, a full pad whose heading jumps 45 degrees or more from
it is taken for a misread and dropped, unless it says so for several frames in a row (then the
prior was wrong).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from zynq.measurement import PadMeasurement
from zynq.pl.fast import FastPipeline
from zynq.pl.pipeline import Pipeline, PLResult
from zynq.ps.classify import PadClassifier, PadMatch
from zynq.ps.geometry import PadGeometry
from zynq.ps.square import SquareFinder, SquareMatch, SquareParams

logger = logging.getLogger(__name__)
MAX_HEADING_JUMP_RAD = math.pi / 4  # half the square's symmetry: beyond it, a misread ...
MAX_REJECTED_FRAMES = 5  # ... unless the full pad says so this many frames in a row; and only
SETTLED_FRAMES = 10      # once the heading has held this many frames (the first sightings at
                         # the view's edge read headings 80 degrees apart)


@dataclass(frozen=True, slots=True)
class Detection:
    """Everything one frame gave: the PL output and the chosen figures (None: no pad).

    ``match`` is the full pad; ``square_match`` the square-only one (only when ``match`` is None).
    """

    pl: PLResult
    match: PadMatch | None
    ring_px: int
    square_px: int
    square_match: SquareMatch | None = None

    @property
    def measurement(self) -> PadMeasurement | None:
        found = self.match or self.square_match
        if found is None:
            return None
        return PadMeasurement(found.x_px, found.y_px, found.theta_rad)


class MarkerDetector:
    """Satisfies :class:`zynq.measurement.PadDetector`; the fast PL path unless told otherwise.

    ``max_gap_frames``: frames without the pad after which the heading prior is forgotten and the
    square-only mode waits for the full pad again. 50 frames (2 s at 25 frames/s): while the pad
    is lost the controller commands no yaw, so the heading stays within the 45 degrees of
    ambiguity, and a pad lost near H_L is recognised from its square alone when it comes back
    (with 10 frames the vehicle had to climb to where the whole pad fits: 10-30 s a time).
    """

    def __init__(self, pipeline: Pipeline | None = None,
                 geometry: PadGeometry | None = None,
                 square_params: SquareParams | None = None, max_gap_frames: int = 50) -> None:
        if max_gap_frames < 0:
            raise ValueError(f"max_gap_frames must be >= 0, got {max_gap_frames}")
        self.pipeline = pipeline or FastPipeline()
        self.classifier = PadClassifier(geometry)
        self.square_finder = SquareFinder(self.classifier.geometry, square_params)
        self.max_gap_frames = max_gap_frames
        self.reset()

    def reset(self) -> None:
        """Forget the heading prior (a fresh landing): square-only needs a full pad first."""
        self._prior_theta: float | None = None
        self._missed = 0
        self._rejected = 0  # full pads in a row whose heading jumped from the prior
        self._streak = 0    # frames since the heading last jumped

    @property
    def prior_heading_rad(self) -> float | None:
        """The heading that resolves the square's symmetry, or None (square-only disabled)."""
        return self._prior_theta

    def detect(self, frame: np.ndarray, ring_px: int, square_px: int) -> Detection:
        pl = self.pipeline.run(frame)
        height, width = frame.shape[:2]
        match = self.classifier.match(pl.table, ring_px, square_px, (width, height))
        if match is not None and not self._consistent(match.theta_rad):
            self._rejected += 1
            if self._streak >= SETTLED_FRAMES and self._rejected < MAX_REJECTED_FRAMES:
                logger.info("full pad at %.0f deg dropped: the heading was %.0f deg a frame ago",
                            math.degrees(match.theta_rad), math.degrees(self._prior_theta or 0.0))
                match = None
            else:
                self._streak = 0  # the heading changed: it must settle again before it guards
        if match is not None:
            self._rejected = 0
        square = None
        if match is None and self._prior_theta is not None:
            square = self.square_finder.match(pl.table, pl.binary, frame, square_px,
                                              self._prior_theta)
        found = match or square
        if found is not None:
            self._prior_theta, self._missed = found.theta_rad, 0
            self._streak += 1
        else:
            self._missed += 1
            if self._missed > self.max_gap_frames:
                self._prior_theta = None
        logger.log(5, "%d objects, pad %s", len(pl.table),
                   "found" if match else "square only" if square else "not found")
        return Detection(pl, match, ring_px, square_px, square)

    def _consistent(self, theta_rad: float) -> bool:
        """Whether a full pad's heading can follow the prior: the vehicle turns a few degrees
        a frame, so a jump of 45 degrees or more is a misread (once, on the built-in vehicle,
        a rectangle half out of view at H_L read the pad 90 degrees off, and the square-only
        mode then followed it down)."""
        if self._prior_theta is None:
            return True
        jump = (theta_rad - self._prior_theta + math.pi) % (2.0 * math.pi) - math.pi
        return abs(jump) < MAX_HEADING_JUMP_RAD

    def measure(self, frame: np.ndarray, ring_px: int, square_px: int) -> PadMeasurement | None:
        return self.detect(frame, ring_px, square_px).measurement
