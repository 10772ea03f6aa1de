"""What the live view costs the control loop: frame-to-setpoint latency with and without it.

    python benchmarks/bench_live_view.py [--landings 2] [--realtime]

Flies the same landing (built-in vehicle, in-process twin, seed 0) three ways, interleaved
``--landings`` times: no view; the view served with no page open; the view with Debian's
Chromium (headless, driven by Playwright) watching the page. Lockstep is paced to the wall
clock from the trigger on, as `land --view` flies it (``--realtime``: the built-in vehicle on
the wall clock instead). Prints, per way, the frame-to-setpoint latency the session measures
(median, p99, max over all cycles), the frames the feed published and the page showed per
second of landing, the load average, and the feed's work per published frame. Figures vary with machine load: run it on an idle machine.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import time
from contextlib import ExitStack

from companion.campaign.starts import StartPose
from companion.live import LiveServer, LiveState
from companion.live.feed import overlay_jpeg
from companion.rig import RigConfig
from companion.session import fly_trial

START = StartPose(2.0, -1.5, 7.0, 45.0)  # land's default start
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]
WAYS = ("no view", "view, no page", "view + Chromium")


def fly(way: str, rig: RigConfig) -> dict:
    with ExitStack() as stack:
        state = page = None
        if way != "no view":
            state = LiveState("bench")
            server = stack.enter_context(LiveServer(state, "127.0.0.1", 0))
        if way == "view + Chromium":
            from playwright.sync_api import sync_playwright

            chromium = stack.enter_context(sync_playwright()).chromium.launch(
                executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS)
            stack.callback(chromium.close)
            page = chromium.new_page(viewport={"width": 1400, "height": 900})
            page.goto(server.url)
        result = fly_trial(rig, START, seed=0, view=state)
        shown = page.evaluate("window.liveStats.framesShown") if page is not None else 0
        if not result.succeeded:
            raise SystemExit(f"{way}: the landing failed ({result.reason})")
        return {"latency_ms": result.frame_to_setpoint_ms, "landing_s": result.time_s,
                "published": state.frames_published if state is not None else 0,
                "shown": shown}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--landings", type=int, default=2, help="landings per way (default 2)")
    parser.add_argument("--realtime", action="store_true",
                        help="the built-in vehicle on the wall clock instead of paced lockstep")
    args = parser.parse_args()
    rig = RigConfig(lockstep=False) if args.realtime else RigConfig(pace=1.0)
    runs: dict[str, list[dict]] = {way: [] for way in WAYS}
    for i in range(args.landings):
        for way in WAYS:
            runs[way].append(fly(way, rig))
            print(f"landing {i + 1}/{args.landings}, {way}: done", flush=True)
    clock = "real time" if args.realtime else "lockstep paced 1x"
    print(f"\n{clock}, {args.landings} landing(s) per way, load average "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'way':<18} {'median ms':>9} {'p99 ms':>7} {'max ms':>7} {'published/s':>11} "
          f"{'shown/s':>8}")
    for way, flown in runs.items():
        latency = sorted(x for run in flown for x in run["latency_ms"])
        landing_s = sum(run["landing_s"] for run in flown)  # frames flow from the trigger on
        print(f"{way:<18} {statistics.median(latency):9.2f} "
              f"{latency[int(0.99 * (len(latency) - 1))]:7.2f} {latency[-1]:7.2f} "
              f"{sum(r['published'] for r in flown) / landing_s:11.1f} "
              f"{sum(r['shown'] for r in flown) / landing_s:8.1f}")
    print(f"\nthe feed's work per published frame (detector, overlay, scaling, JPEG): "
          f"{overlay_cost_ms():.2f} ms median")


def overlay_cost_ms(frames: int = 100) -> float:
    """Median wall time of one published frame's work, on frames of a descent."""
    import numpy as np

    from sitl.camera import Camera, CameraParams
    from sitl.marker import expected_sizes_px
    from sitl.pose import Pose
    from sitl.world import World, WorldParams
    from zynq.ps import MarkerDetector

    camera = Camera(CameraParams(), World(WorldParams(), seed=np.random.default_rng(0)))
    detector = MarkerDetector()
    times = []
    for i in range(frames):
        altitude = 7.0 - 6.0 * i / frames
        image = camera.render_gray(Pose(0.2, -0.1, -altitude, 0.0, 0.0, 0.3))
        started = time.perf_counter()
        overlay_jpeg(detector, image, altitude, expected_sizes_px(altitude))
        times.append(time.perf_counter() - started)
    return statistics.median(times[5:]) * 1e3  # the first frames compile the detector


if __name__ == "__main__":
    main()
