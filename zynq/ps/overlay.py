"""The detector's view, as the paper's second monitor showed it: boxes, centre, axes, text."""

from __future__ import annotations

import math

import cv2
import numpy as np

from zynq.pl.objects import PLObject
from zynq.ps.detector import Detection

_RING_BGR = (0, 200, 0)
_SQUARE_BGR = (0, 0, 255)
_RECT_BGR = (255, 80, 0)
_AXIS_BGR = (0, 255, 255)
_TEXT_BGR = (255, 255, 255)


def _box(img: np.ndarray, obj: PLObject, colour: tuple[int, int, int], label: str) -> None:
    cv2.rectangle(img, (obj.x_min, obj.y_min), (obj.x_max, obj.y_max), colour, 2)
    cv2.putText(img, label, (obj.x_min, max(12, obj.y_min - 5)), cv2.FONT_HERSHEY_SIMPLEX,
                0.5, colour, 1, cv2.LINE_AA)


def _text(img: np.ndarray, lines: list[str]) -> None:
    for i, line in enumerate(lines):
        org = (10, 28 + 26 * i)
        cv2.putText(img, line, org, cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 4, cv2.LINE_AA)
        cv2.putText(img, line, org, cv2.FONT_HERSHEY_SIMPLEX, 0.7, _TEXT_BGR, 1, cv2.LINE_AA)


def draw_overlay(frame: np.ndarray, detection: Detection,
                 altitude_m: float | None = None) -> np.ndarray:
    """A BGR copy of ``frame`` with ring, square and rectangle boxed, the pad's centre and axes
    (heading axis to the square, and across it), and altitude, position and angle as text."""
    img = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame.copy()
    height, width = img.shape[:2]
    centre = (width - 1) / 2.0, (height - 1) / 2.0
    cv2.drawMarker(img, (round(centre[0]), round(centre[1])), (200, 200, 200),
                   cv2.MARKER_CROSS, 20, 1)
    lines = [f"altitude {altitude_m:.2f} m" if altitude_m is not None else "altitude ?",
             f"C {detection.ring_px} px  S {detection.square_px} px"]
    match = detection.match
    if match is None:
        lines.append("pad: not found")
        _text(img, lines)
        return img
    if match.ring is not None:
        _box(img, match.ring, _RING_BGR, "ring")
    _box(img, match.square, _SQUARE_BGR, "square")
    _box(img, match.rectangle, _RECT_BGR, "rectangle")
    px, py = centre[0] + match.x_px, centre[1] + match.y_px
    length = max(20.0, 0.5 * detection.ring_px)
    # Heading: clockwise from image up; the cross axis is a quarter turn clockwise from it.
    for angle, scale in ((match.theta_rad, 1.0), (match.theta_rad + math.pi / 2, 0.6)):
        dx, dy = math.sin(angle) * length * scale, -math.cos(angle) * length * scale
        cv2.arrowedLine(img, (round(px), round(py)), (round(px + dx), round(py + dy)),
                        _AXIS_BGR, 2, cv2.LINE_AA, tipLength=0.15)
    cv2.circle(img, (round(px), round(py)), 5, _AXIS_BGR, -1, cv2.LINE_AA)
    lines += [f"x {match.x_px:+.1f} px  y {match.y_px:+.1f} px",
              f"theta {math.degrees(match.theta_rad):+.2f} deg"
              + ("" if match.ring is not None else "  (ring cut: square+rectangle)")]
    _text(img, lines)
    return img
