"""The PS (ARM) part of the DUT: marker analysis on the PL's object list.

:class:`MarkerDetector` is the twin's :class:`zynq.measurement.PadDetector`.
"""

from zynq.ps.classify import PadClassifier, PadMatch
from zynq.ps.detector import Detection, MarkerDetector
from zynq.ps.geometry import PadGeometry

__all__ = ["Detection", "MarkerDetector", "PadClassifier", "PadGeometry", "PadMatch"]
