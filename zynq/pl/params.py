"""The PL pipeline's fixed-point formats and tunable parameters, shared by both implementations.

Fixed by the datapath (both implementations and the HDL must agree on them bit for bit):

- grey: ``Y = (3735*B + 19235*G + 9798*R + 2**14) >> 15`` (BT.601 weights in Q0.15, rounded;
  the weights sum to 2**15 so white stays 255);
- low-pass: 5x5 binomial kernel ``[1 4 6 4 1]^T [1 4 6 4 1]`` (sum 256), ``(acc + 128) >> 8``,
  image border replicated;
- per-pixel threshold: bilinear interpolation between block centres with weights in Q0.8
  (``w = round(frac * 256)``, ties up), ``(acc + 2**15) >> 16``, clamped to the outer centres.
"""

from __future__ import annotations

from dataclasses import dataclass

GREY_WEIGHTS_BGR = (3735, 19235, 9798)
GREY_SHIFT = 15
GAUSS_TAPS = (1, 4, 6, 4, 1)
GAUSS_SHIFT = 8
WEIGHT_BITS = 8


@dataclass(frozen=True, slots=True)
class PipelineParams:
    """What may be tuned without changing the datapath's arithmetic.

    ``block_px``: side of the square threshold blocks; frame sides must be multiples of it
    (1280x720 -> 32x18 blocks). A block is low-contrast, and sets no threshold of its own, when
    its blurred ``max - min`` is below ``min_contrast`` grey levels or below
    ``min_relative_contrast / 256`` of its ``max``. Relative contrast does not change with the
    light: the pad's black-on-white blocks reach about 0.9, ground texture about 0.4-0.5, so
    0.7 keeps texture out without losing a pad in shadow. ``fill_passes``: how many blocks away
    a low-contrast block may inherit a threshold (see ``zynq.pl.blocks.block_thresholds``);
    beyond that it is background. ``threshold_fraction``: a block's threshold is
    ``min + ((max - min) * threshold_fraction >> 8)``; 96 (0.375) rather than the mid-range 128
    keeps a white sheet in shadow (about 0.55 of the lit sheet) on the background side when a
    shadow edge crosses the pad, and erodes figures evenly (centroids keep their place).
    """

    block_px: int = 40
    min_contrast: int = 32
    min_relative_contrast: int = 179
    threshold_fraction: int = 96
    fill_passes: int = 3

    def __post_init__(self) -> None:
        if not 2 <= self.block_px <= 255:  # at 256 OpenCV's exact resize rounds differently
            raise ValueError(f"block_px must be in 2..255, got {self.block_px}")
        if not 1 <= self.min_contrast <= 255:
            raise ValueError(f"min_contrast must be in 1..255, got {self.min_contrast}")
        if not 0 <= self.min_relative_contrast <= 256:
            raise ValueError(
                f"min_relative_contrast must be in 0..256, got {self.min_relative_contrast}")
        if not 0 <= self.threshold_fraction <= 255:
            raise ValueError(
                f"threshold_fraction must be in 0..255, got {self.threshold_fraction}")
        if not 0 <= self.fill_passes <= 64:
            raise ValueError(f"fill_passes must be in 0..64, got {self.fill_passes}")

    def grid_shape(self, height: int, width: int) -> tuple[int, int]:
        """Blocks down and across a frame of this size; ValueError if it does not tile."""
        if height % self.block_px or width % self.block_px or height == 0 or width == 0:
            raise ValueError(
                f"frame {width}x{height} is not a whole number of {self.block_px}-px blocks")
        return height // self.block_px, width // self.block_px
