"""Where a frame's time goes in the fast detector: each step of the PL fast path and the PS.

Runs the steps of :class:`zynq.pl.FastPipeline` one after the other on the bench's 6 rendered
1280x720 BGR frames (``hil-landing bench detector`` uses the same frames), single-threaded,
timing each step on its own (the timer calls add a little), and prints per step the median over
all frames of the wall-clock time, then the sum. The output of every step feeds the next, as in
``FastPipeline.run``, whose objects it is checked against on each frame first.

    python benchmarks/bench_detector_stages.py [--frames N]

Figures depend on the machine's load: quote the printed load average with them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import cv2
import numpy as np

from zynq.pl import FastPipeline
from zynq.pl.objects import canonical_table
from zynq.pl.runs import find_runs, merge_runs
from zynq.ps.bench import rendered_frames
from zynq.ps.classify import PadClassifier

STEPS = ("grey", "blur", "block grid (min/max, fill)", "threshold + compare", "find runs",
         "merge runs", "canonical order", "PS: classify")


def time_steps(pipeline: FastPipeline, classifier: PadClassifier, frame: np.ndarray,
               sizes: tuple[int, int]) -> tuple[list[float], np.ndarray]:
    """Seconds each step took on ``frame``, in the order of :data:`STEPS`, and the objects."""
    clock = time.perf_counter
    marks = [clock()]
    grey = pipeline.grey(frame)
    marks.append(clock())
    blurred = pipeline.blurred(grey)
    marks.append(clock())
    grid = pipeline.block_grid(blurred)
    marks.append(clock())
    binary, box = pipeline.threshold(blurred, grid)
    marks.append(clock())
    runs = find_runs(binary, box if box is not None else (0, 0, 0, 0))
    marks.append(clock())
    objects = merge_runs(*runs)
    marks.append(clock())
    table = canonical_table(objects)
    marks.append(clock())
    classifier.match(table, *sizes, (frame.shape[1], frame.shape[0]))
    marks.append(clock())
    return [b - a for a, b in zip(marks, marks[1:])], table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=3000, help="frames to time (default 3000)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    frames, sizes = rendered_frames()
    pipeline, classifier = FastPipeline(), PadClassifier()
    for frame, size in zip(frames, sizes):  # warm-up, and the steps are those of run()
        _, table = time_steps(pipeline, classifier, frame, size)
        assert np.array_equal(table, pipeline.run(frame).table)
    load = os.getloadavg()[0]
    samples = [time_steps(pipeline, classifier, frames[i % len(frames)],
                          sizes[i % len(frames)])[0] for i in range(args.frames)]
    medians = [statistics.median(step) * 1e3 for step in zip(*samples)]
    print(f"fast detector steps, 1280x720 BGR, {args.frames} frames, 1 thread, "
          f"load average {load:.2f} (median ms per frame):")
    for name, ms in zip(STEPS, medians):
        print(f"  {name:<28} {ms:6.3f}")
    print(f"  {'sum':<28} {sum(medians):6.3f}")


if __name__ == "__main__":
    main()
