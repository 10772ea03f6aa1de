"""Render throughput of the downward camera at 1280x720, single-threaded.

Flies a landing-like trajectory (a spiral descent from 12 m to 1 m with yaw, roll and pitch
wobbling up to 15 degrees) twice: the first pass bakes the ground maps it needs (reported
separately, it happens once per world), the second is timed. Prints frames per second for the
grey path (what the DUT's pipeline consumes) and the BGR path, for the default (cluttered, noisy)
world and the clean one, plus a bare 2048x2048-source warpPerspective for scale.

    python benchmarks/bench_render.py [--frames N] [--threads T]

Figures depend on the machine's load: quote the printed load average with them.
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


def trajectory(frames: int) -> list[Pose]:
    poses = []
    for i in range(frames):
        s = i / max(frames - 1, 1)
        alt = 12.0 - 11.0 * s
        angle = 6.0 * math.pi * s
        poses.append(Pose.from_cli(0.3 * alt * math.cos(angle), 0.3 * alt * math.sin(angle), alt,
                                   360.0 * s, 15.0 * math.sin(9 * angle), 15.0 * math.cos(7 * angle)))
    return poses


def time_frames(render, poses: list[Pose]) -> float:
    start = time.perf_counter()
    for pose in poses:
        render(pose)
    return time.perf_counter() - start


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
    poses = trajectory(args.frames)
    print(f"render benchmark: 1280x720, {args.frames} frames, OpenCV {cv2.__version__}, "
          f"{args.threads} thread(s), load average {os.getloadavg()[0]:.2f} "
          f"on {os.cpu_count()} cores")
    g_ms, c_ms = bare_warp_ms()
    print(f"  bare warpPerspective 2048^2 source -> 1280x720: grey {g_ms:.2f} ms, "
          f"BGR {c_ms:.2f} ms")
    for name, params in (("default", WorldParams()), ("clean", WorldParams.clean())):
        camera = Camera(CameraParams(), World(params, seed=1))
        bake = time_frames(camera.render_gray, poses)
        maps = len(camera.world._maps)
        for path, render in (("grey", camera.render_gray), ("BGR", camera.render)):
            elapsed = time_frames(render, poses)
            print(f"  {name:7s} world {path:4s}: {args.frames / elapsed:7.1f} frames/s "
                  f"({elapsed / args.frames * 1e3:.2f} ms/frame)")
        print(f"  {name:7s} world: first pass incl. baking {maps} cached maps {bake:.2f} s")


if __name__ == "__main__":
    main()
