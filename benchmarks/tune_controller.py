"""Fly the landing controller over the paper's start distribution without MAVLink and print figures.

Uses the closed-loop harness of ``tests/zynq/test_closed_loop.py`` (first-order-lag vehicle that
tilts with its acceleration, seeded sensor noise, optional autopilot velocity drift) with the
camera's ground truth, or with ``--detector`` the rendered frames through ``zynq.ps``. Any
``ControllerConfig`` field can be overridden to compare settings:

    python benchmarks/tune_controller.py --trials 100 --drift 0.1
    python benchmarks/tune_controller.py --trials 20 --set k1_height_m_s=3.0 --set dwell_s=0.5
    python benchmarks/tune_controller.py --trials 10 --detector
    python benchmarks/tune_controller.py --trials 40 --gain 0.55 --tau 1.5 --drift 0.1 --t-max 120

Errors are taken after an ideal vertical descent from the handover (no drift once `l:` is sent,
unless ``--drift-after-land``);
time is from the trigger to touchdown with the 0.7 m/s land speed.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "tests" / "zynq"))

from sitl.camera import Camera, CameraParams  # noqa: E402
from sitl.pose import Pose  # noqa: E402
from sitl.world import World, WorldParams  # noqa: E402
from test_closed_loop import detector, fly, ground_truth  # noqa: E402
from zynq.controller import ControllerConfig  # noqa: E402


def parse_overrides(items: list[str]) -> dict[str, object]:
    fields = {f.name: f for f in dataclasses.fields(ControllerConfig)}
    out: dict[str, object] = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in fields:
            raise SystemExit(f"tune_controller: no ControllerConfig field {name!r}")
        out[name] = value if name == "altitude_reference" else float(value)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--drift", type=float, default=0.0,
                        help="autopilot velocity drift sigma, m/s (the built-in vehicle: 0.1)")
    parser.add_argument("--tau", type=float, default=0.5, help="vehicle velocity lag, s")
    parser.add_argument("--gain", type=float, default=1.0,
                        help="share of a horizontal command the vehicle makes (PX4 SIH: 0.55)")
    parser.add_argument("--t-max", type=float, default=60.0,
                        help="a landing not done by then is a timeout, s")
    parser.add_argument("--drift-after-land", action="store_true",
                        help="keep the drift during the autopilot's land (as PX4 on its estimate)")
    parser.add_argument("--detector", action="store_true",
                        help="render frames and run the real detector (slow)")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    args = parser.parse_args()

    config = ControllerConfig(**parse_overrides(args.set))
    camera = Camera(CameraParams(), World(WorldParams(), seed=args.seed))
    measure = detector(camera) if args.detector else ground_truth(camera)
    rng = np.random.default_rng(args.seed)
    flights = []
    wall = time.perf_counter()
    for _ in range(args.trials):
        alt = rng.uniform(5, 10)
        start = Pose.from_cli(rng.uniform(-alt / 3, alt / 3), rng.uniform(-alt / 2, alt / 2),
                              alt, rng.uniform(0, 360))
        flights.append(fly(start, measure, rng, config, drift_sigma_m_s=args.drift,
                           tau_xy_s=args.tau, gain_xy=args.gain, t_max_s=args.t_max,
                           drift_after_land=args.drift_after_land))
    wall = time.perf_counter() - wall
    ok = [f for f in flights if f.landed]
    source = "detector" if args.detector else "ground truth"
    print(f"trials {len(flights)}  landed {len(ok)}  ({source}, "
          f"drift {args.drift} m/s{' also after l:' if args.drift_after_land else ''}, "
          f"vehicle lag {args.tau} s, gain {args.gain})")
    if ok:
        def rmse(values: list[float]) -> float:
            return math.sqrt(float(np.mean(np.square(values))))
        times = [f.time_s for f in ok]
        print(f"RMSE x {rmse([f.error_north_m for f in ok]):.4f} m  y "
              f"{rmse([f.error_east_m for f in ok]):.4f} m  heading "
              f"{rmse([f.error_heading_rad for f in ok]):.4f} rad  max |error| "
              f"{max(f.error_m for f in ok):.3f} m")
        print(f"time s: mean {np.mean(times):.1f}  median {np.median(times):.1f}  max "
              f"{max(times):.1f}  min {min(times):.1f}  (align dwell done at mean "
              f"{np.mean([f.descent_start_s for f in ok]):.1f} s)")
        counted = [f.time_s if f.landed else args.t_max for f in flights]
        print(f"time s, timeouts counted at {args.t_max:g} s: mean {np.mean(counted):.1f}  "
              f"p90 {np.percentile(counted, 90):.1f}")
        print(f"handover: altitude mean {np.mean([f.handover_altitude_m for f in ok]):.2f} m, "
              f"speed mean {np.mean([f.handover_speed_m_s for f in ok]):.3f} m/s")
    print(f"wall {wall:.1f} s for {len(flights)} trials (2 shared cores, other engineers' load)")
    return 0 if len(ok) == len(flights) else 1


if __name__ == "__main__":
    raise SystemExit(main())
