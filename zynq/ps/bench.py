"""``hil-landing bench detector``: frames/s of the detector paths and of OpenCV's ArUco detector.

All figures come from one run on the same rendered 1280x720 BGR frames (the simulator's world
with texture, shadows, distractors and noise); ArUco runs on one of those frames with a 4x4
ArUco marker pasted in the middle. Wall-clock figures depend on the machine's load, so each is
measured in :data:`WINDOWS` equal windows: the ``*_fps`` keys are the median window, the
``*_best_fps`` keys the best one; the JSON also carries the 1-minute load average seen at the
start and, for single-threaded runs, frames per CPU-second of this process (``*_cpu_fps``).
"""

from __future__ import annotations

import logging
import os
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from zynq.pl import FastPipeline, ReferencePipeline
from zynq.ps.detector import MarkerDetector

logger = logging.getLogger(__name__)

WINDOWS = 10  # measurement windows per figure

# Poses (north m, east m, altitude m, yaw deg, roll deg, pitch deg) with the whole pad in view.
_POSES = ((0.0, 0.0, 3.0, 0.0, 0.0, 0.0), (0.5, -0.8, 5.0, 40.0, 4.0, -3.0),
          (-0.5, 1.0, 7.0, 130.0, -6.0, 5.0), (2.0, -2.0, 9.0, 250.0, 8.0, 2.0),
          (-1.5, 3.0, 11.0, 320.0, -3.0, -9.0), (1.0, 0.5, 4.0, 200.0, 10.0, 10.0))


def rendered_frames(seed: int = 0) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
    """The benchmark's frames and the expected (C, S) sizes for each."""
    from sitl.camera import Camera, CameraParams
    from sitl.marker import expected_sizes_px
    from sitl.pose import Pose
    from sitl.world import World, WorldParams

    camera = Camera(CameraParams(), World(WorldParams(), seed=seed))
    frames, sizes = [], []
    for north, east, alt, yaw, roll, pitch in _POSES:
        frames.append(camera.render(Pose.from_cli(north, east, alt, yaw, roll, pitch)))
        sizes.append(expected_sizes_px(alt))
    return frames, sizes


def aruco_frame(frame: np.ndarray, side_px: int = 200) -> np.ndarray:
    """``frame`` with a DICT_4X4_50 marker (id 7, white quiet zone) pasted at its centre."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    marker = cv2.aruco.generateImageMarker(dictionary, 7, side_px)
    quiet = side_px // 6
    tile = cv2.copyMakeBorder(marker, quiet, quiet, quiet, quiet, cv2.BORDER_CONSTANT, value=255)
    out = frame.copy()
    h, w = tile.shape
    top, left = (out.shape[0] - h) // 2, (out.shape[1] - w) // 2
    out[top:top + h, left:left + w] = tile[:, :, None]
    return out


@dataclass(frozen=True, slots=True)
class Rate:
    """Calls per second: the median and the best of several equal windows by the wall clock,
    and over all windows per CPU-second of this process (single-threaded calls only)."""

    median: float
    best: float
    cpu: float


def _rate(step: Callable[[int], object], count: int, seconds: float, min_calls: int = 3,
          windows: int = WINDOWS) -> Rate:
    """How fast ``step(i)`` runs, over ``windows`` windows of ``seconds / windows`` each (and at
    least ``min_calls`` calls a window). On a shared machine other processes and the host only
    ever slow a window down, so the median is the typical figure and the best the machine's."""
    step(0)  # warm-up (first-call allocations, numba's compiled-code load)
    rates, calls_total = [], 0
    cpu_start = time.process_time()
    for _ in range(windows):
        calls, start = 0, time.perf_counter()
        while calls < min_calls or time.perf_counter() - start < seconds / windows:
            step((calls_total + calls) % count)
            calls += 1
        rates.append(calls / (time.perf_counter() - start))
        calls_total += calls
    cpu = time.process_time() - cpu_start
    return Rate(statistics.median(rates), max(rates), calls_total / max(cpu, 1e-9))


def _with_threads(threads: int, fn: Callable[[], Rate]) -> Rate:
    previous = cv2.getNumThreads()
    cv2.setNumThreads(threads)
    try:
        return fn()
    finally:
        cv2.setNumThreads(previous)


def bench_detector(seconds: float = 2.0, frames: Sequence[np.ndarray] | None = None,
                   sizes: Sequence[tuple[int, int]] | None = None) -> dict[str, object]:
    """Frames/s of: the fast detector (PL fast path + PS) with 1 OpenCV thread and with the
    default, the fast PL alone with 1 thread, the reference-model detector, and ArUco."""
    if frames is None or sizes is None:
        frames, sizes = rendered_frames()
    load = os.getloadavg()[0]
    fast = MarkerDetector(FastPipeline())
    reference = MarkerDetector(ReferencePipeline())
    pl = FastPipeline()
    n = len(frames)
    found = sum(fast.measure(f, *s) is not None for f, s in zip(frames, sizes))

    def detect_fast(i: int) -> object:
        return fast.measure(frames[i], *sizes[i])

    aruco_img = aruco_frame(frames[0])
    aruco = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50),
                                    cv2.aruco.DetectorParameters())
    _, ids, _ = aruco.detectMarkers(aruco_img)

    def detect_aruco(_: int) -> object:
        return aruco.detectMarkers(aruco_img)

    default_threads = cv2.getNumThreads()
    fast_1 = _with_threads(1, lambda: _rate(detect_fast, n, seconds))
    fast_default = _rate(detect_fast, n, seconds)
    pl_1 = _with_threads(1, lambda: _rate(lambda i: pl.run(frames[i]), n, seconds))
    ref = _with_threads(1, lambda: _rate(lambda i: reference.measure(frames[i], *sizes[i]), n,
                                         seconds / 2, min_calls=1, windows=n))
    aruco_default = _rate(detect_aruco, 1, seconds)
    aruco_1 = _with_threads(1, lambda: _rate(detect_aruco, 1, seconds))
    figures: dict[str, object] = {
        "fast_1thread_fps": fast_1.median, "fast_default_fps": fast_default.median,
        "fast_pl_1thread_fps": pl_1.median, "reference_fps": ref.median,
        "aruco_fps": aruco_default.median, "aruco_1thread_fps": aruco_1.median,
        # The best window: the machine's speed with the least disturbance.
        "fast_1thread_best_fps": fast_1.best, "fast_pl_1thread_best_fps": pl_1.best,
        "aruco_1thread_best_fps": aruco_1.best,
        # Per CPU-second of this process: the same calls on an otherwise idle core.
        "fast_1thread_cpu_fps": fast_1.cpu, "fast_pl_1thread_cpu_fps": pl_1.cpu,
        "reference_cpu_fps": ref.cpu, "aruco_1thread_cpu_fps": aruco_1.cpu,
    }
    figures = {k: round(v, 1) for k, v in figures.items()}  # type: ignore[arg-type]
    figures.update({"frame": "1280x720 BGR", "frames": n, "pads_found": found,
                    "aruco_found": ids is not None and len(ids) == 1,
                    "default_threads": default_threads, "load_avg_1min": round(load, 2)})
    logger.info("bench detector: %s", figures)
    return figures
