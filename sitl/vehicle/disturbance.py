"""Seeded random processes: wind gusts and the estimator's errors.

Both are first-order Gauss-Markov processes per axis (exponentially correlated noise with a
given standard deviation and time constant). Normal samples are drawn from the passed-in
``numpy.random.Generator`` in batches, because one draw per physics step costs more than the
rest of the step.
"""

from __future__ import annotations

import math

import numpy as np

_BATCH = 3 * 512


class GaussMarkov3:
    """Three independent Gauss-Markov processes, stepped at a fixed ``dt_s``; ``sigma`` is one
    standard deviation for all three axes or one per axis."""

    __slots__ = ("value", "_a", "_b", "_rng", "_normals", "_index", "_active")

    def __init__(self, sigma: float | tuple[float, float, float], time_constant_s: float,
                 dt_s: float, rng: np.random.Generator) -> None:
        sigmas = (sigma,) * 3 if isinstance(sigma, (int, float)) else tuple(sigma)
        if len(sigmas) != 3 or min(sigmas) < 0 or time_constant_s <= 0 or dt_s <= 0:
            raise ValueError("sigma must be >= 0 (one or three), time constant and dt > 0")
        self._a = math.exp(-dt_s / time_constant_s)
        # Stationary variance sigma^2 requires this innovation scale.
        scale = math.sqrt(1.0 - self._a * self._a)
        self._b = [s * scale for s in sigmas]
        self._rng = rng
        self._active = max(sigmas) > 0
        self._normals: list[float] = []
        self._index = 0
        self.value = [0.0, 0.0, 0.0]

    def step(self) -> list[float]:
        if not self._active:
            return self.value
        i = self._index
        if i + 3 > len(self._normals):
            self._normals = self._rng.standard_normal(_BATCH).tolist()
            i = 0
        n = self._normals
        a, (bx, by, bz) = self._a, self._b
        v = self.value
        self.value = [a * v[0] + bx * n[i], a * v[1] + by * n[i + 1], a * v[2] + bz * n[i + 2]]
        self._index = i + 3
        return self.value
