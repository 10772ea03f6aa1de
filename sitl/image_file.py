"""Writing the images the commands produce (renders, overlays), with one-line errors."""

from __future__ import annotations

import cv2
import numpy as np


def check_writable_image(path: str) -> None:
    """ValueError unless OpenCV has a writer for this file name's extension (checked before
    work is done, so a bad ``--out`` costs nothing)."""
    if not cv2.haveImageWriter(path):
        raise ValueError(f"cannot write {path!r}: use .png, .jpg, .bmp or .tif")


def write_image(path: str, image: np.ndarray) -> None:
    """Write ``image`` to ``path``; ValueError for an unknown extension, OSError if it fails."""
    check_writable_image(path)
    if not cv2.imwrite(path, image):
        raise OSError(f"could not write {path!r}")
