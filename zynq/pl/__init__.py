"""The PL (FPGA) part of the DUT: grey, 5x5 low-pass, block adaptive threshold, labelling.

Two implementations behind :class:`Pipeline`: :class:`FastPipeline` (OpenCV/NumPy) and
:class:`ReferencePipeline` (bit-exact integer model with every stage exposed). Both give the
same binary image and object table; see docs/detector.md for the fixed-point formats.
"""

from zynq.pl.fast import FastPipeline
from zynq.pl.objects import COLUMNS, PLObject
from zynq.pl.params import PipelineParams
from zynq.pl.pipeline import Pipeline, PLResult
from zynq.pl.reference import ReferencePipeline, ReferenceStages

__all__ = ["COLUMNS", "FastPipeline", "PLObject", "PLResult", "Pipeline", "PipelineParams",
           "ReferencePipeline", "ReferenceStages"]
