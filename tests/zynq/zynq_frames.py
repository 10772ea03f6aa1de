"""Frames drawn with OpenCV for the zynq tests that need no renderer (imported by file name:
pytest puts this directory on sys.path)."""

from __future__ import annotations

import math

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


SQUARE = 40  # px: a pad seen from about 5.5 m
RING = 5 * SQUARE


def draw_pad(centre: tuple[float, float], theta_deg: float, ring: bool = True,
             rect_along_axis: bool = False, square: bool = True,
             rect: bool = True) -> np.ndarray:
    """A white sheet with the reference marker, heading ``theta_deg`` clockwise from up."""
    img = np.full((720, 1280, 3), 110, np.uint8)
    cx, cy = centre
    t = math.radians(theta_deg)
    ax, ay = math.sin(t), -math.cos(t)  # heading axis in the image
    sheet = ((cx, cy), (RING * 1.11, RING * 1.11), theta_deg)
    cv2.fillPoly(img, [np.round(cv2.boxPoints(sheet)).astype(np.int32)], (230, 230, 230))
    if ring:
        cv2.circle(img, (round(cx), round(cy)), round(RING * 0.455), (25, 25, 25),
                   round(RING * 0.09))
    offset = 0.30 / 0.342 * SQUARE  # centre -> centroid, from the marker's proportions
    if square:
        box = ((cx + ax * offset, cy + ay * offset), (SQUARE, SQUARE), theta_deg)
        cv2.fillPoly(img, [np.round(cv2.boxPoints(box)).astype(np.int32)], (25, 25, 25))
    if rect:
        size = (SQUARE, 2.5 * SQUARE) if rect_along_axis else (2.5 * SQUARE, SQUARE)
        box = ((cx - ax * offset, cy - ay * offset), size, theta_deg)
        cv2.fillPoly(img, [np.round(cv2.boxPoints(box)).astype(np.int32)], (25, 25, 25))
    return img
