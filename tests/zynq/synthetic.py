"""Small synthetic frames drawn with OpenCV, for PL tests that need no renderer."""

from __future__ import annotations

import cv2
import numpy as np


def lit_frame(rng: np.random.Generator, width: int = 320, height: int = 240,
              gradient: float = 0.0, noise: float = 4.0) -> np.ndarray:
    """A BGR ground with per-channel tint, a horizontal lighting gradient and Gaussian noise,
    carrying a few dark figures (ring, square, rotated rectangle, blob)."""
    base = np.full((height, width, 3), (150, 170, 160), np.float64)
    base *= np.linspace(1.0 - gradient, 1.0, width)[None, :, None]
    img = np.clip(base + rng.normal(0.0, noise, base.shape), 0, 255).astype(np.uint8)
    cx, cy = int(rng.integers(60, width - 60)), int(rng.integers(60, height - 60))
    cv2.circle(img, (cx, cy), 50, (25, 30, 20), 9, lineType=cv2.LINE_AA)
    cv2.rectangle(img, (cx - 8, cy - 30), (cx + 8, cy - 14), (30, 25, 35), -1)
    box = cv2.boxPoints(((float(cx), float(cy + 15)), (40.0, 14.0), float(rng.uniform(0, 180))))
    cv2.fillPoly(img, [np.round(box).astype(np.int32)], (20, 20, 20), lineType=cv2.LINE_AA)
    x, y = int(rng.integers(5, width - 40)), int(rng.integers(5, height - 40))
    cv2.ellipse(img, (x + 15, y + 15), (15, 7), float(rng.uniform(0, 180)), 0, 360,
                (40, 40, 40), -1)
    return img
