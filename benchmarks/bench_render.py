"""Render throughput of the downward camera at 1280x720, single-threaded.

Three workloads, each for the grey path (what the DUT's pipeline consumes) and the BGR path:
- hover: steady state, one pose jittering by centimetres (the per-frame cost alone);
- landing: a 30 fps landing from 10 m (converging from an offset, yawing, tilting up to 8
  degrees at 0.5 Hz, descending to 1 m), ground maps baked on the way included;
- stress: a fast spiral with 15-degree tilt swings at ~1.4 Hz, which keeps re-baking maps.
Plus a bare 2048x2048-source warpPerspective for scale.

    python benchmarks/bench_render.py [--frames N] [--threads T]

Figures depend on the machine's load: quote the printed load average with them. Per run it
prints the wall-clock rate (everything included), the median wall frame time (the typical
frame; map bakes are rare frames) and the rate in CPU time of this process (which leaves out
the time other processes held the core).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import cv2
import numpy as np

from sitl.camera import Camera, CameraParams
from sitl.pose import Pose
from sitl.world import World, WorldParams


def landing(frames: int) -> list[Pose]:
    poses = []
    for i in range(frames):
        t = i / 30.0
        s = i / max(frames - 1, 1)
        converge = math.exp(-4.0 * s)
        wobble = 2 * math.pi * 0.5 * t
        poses.append(Pose.from_cli(2.5 * converge, -4.0 * converge, 10.0 - 9.0 * s, 40 + 90 * s,
                                   8.0 * math.sin(wobble), 8.0 * math.cos(1.3 * wobble)))
    return poses


def stress(frames: int) -> list[Pose]:
    poses = []
    for i in range(frames):
        s = i / max(frames - 1, 1)
        alt = 12.0 - 11.0 * s
        angle = 6.0 * math.pi * s
        poses.append(Pose.from_cli(0.3 * alt * math.cos(angle), 0.3 * alt * math.sin(angle), alt,
                                   360.0 * s, 15.0 * math.sin(9 * angle),
                                   15.0 * math.cos(7 * angle)))
    return poses


def hover(frames: int) -> list[Pose]:
    rng = np.random.default_rng(0)
    return [Pose.from_cli(*(rng.normal(0.0, 0.01, 2)), 6.0, 30.0 + rng.normal(0.0, 0.2),
                          rng.normal(0.0, 0.2), rng.normal(0.0, 0.2)) for _ in range(frames)]


def time_frames(render, poses: list[Pose]) -> tuple[np.ndarray, float]:
    """Wall seconds per frame, and the CPU seconds of the whole run (which leave out the time
    other processes held the core: on a shared machine the better single-core figure)."""
    times = np.empty(len(poses))
    cpu_start = time.process_time()
    for i, pose in enumerate(poses):
        start = time.perf_counter()
        render(pose)
        times[i] = time.perf_counter() - start
    return times, time.process_time() - cpu_start


def bare_warp_ms(repeats: int = 50) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    gray = rng.integers(0, 256, (2048, 2048), np.uint8)
    bgr = rng.integers(0, 256, (2048, 2048, 3), np.uint8)
    a = math.radians(30)
    h = np.array([[math.cos(a), -math.sin(a), 1000], [math.sin(a), math.cos(a), 300],
                  [1e-6, 2e-6, 1.0]])
    out = []
    for src in (gray, bgr):
        start = time.perf_counter()
        for _ in range(repeats):
            cv2.warpPerspective(src, h, (1280, 720), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
        out.append((time.perf_counter() - start) / repeats * 1e3)
    return out[0], out[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--threads", type=int, default=1, help="OpenCV threads (1 = single)")
    args = parser.parse_args()
    cv2.setNumThreads(args.threads)
    print(f"render benchmark: 1280x720, {args.frames} frames per run, OpenCV {cv2.__version__}, "
          f"{args.threads} thread(s), load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    g_ms, c_ms = bare_warp_ms()
    print(f"  bare warpPerspective 2048^2 source -> 1280x720: grey {g_ms:.2f} ms, "
          f"BGR {c_ms:.2f} ms")
    for world_name, params in (("default", WorldParams()), ("clean", WorldParams.clean())):
        for run_name, make in (("hover", hover), ("landing", landing), ("stress", stress)):
            poses = make(args.frames)
            for path in ("grey", "BGR"):
                camera = Camera(CameraParams(), World(params, seed=1))
                render = camera.render_gray if path == "grey" else camera.render
                if run_name == "hover":
                    render(poses[0])  # bake the one map outside the timing
                times, cpu = time_frames(render, poses)
                print(f"  {world_name:7s} {run_name:7s} {path:4s}: wall {1 / times.mean():6.1f} "
                      f"frames/s, median frame {np.median(times) * 1e3:5.2f} ms; CPU "
                      f"{len(poses) / cpu:6.1f} frames/s ({cpu / len(poses) * 1e3:5.2f} ms)")


if __name__ == "__main__":
    main()
