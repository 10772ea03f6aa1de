"""Where a default campaign trial's CPU seconds go, by part and by phase.

    python benchmarks/profile_trial.py [--trials 6] [--seed 0]

Flies one warm-up trial (numba's cache, the first ground maps), then ``--trials`` trials of the
default campaign in this process, with OpenCV on one thread (as each of a campaign's workers
effectively is, two workers on two cores). A few coarse functions are timed with
``time.process_time`` each, exclusive of the timed functions they call: the camera's render,
the DUT's detector, the rest of the DUT link and twin, the vehicle (physics, autopilot and its
MAVLink endpoint), the flight-controller client's reading of MAVLink, the gimbal and the ground
flow. cProfile is not used: its cost per Python call inflates the many small MAVLink and physics
calls several times over against OpenCV's few large ones.
"""

from __future__ import annotations

import argparse
import functools
import time
from collections import defaultdict

import cv2

from companion.campaign.runner import CampaignConfig, plan_trials, run_trial

# (part, "module:Class.method") of the functions timed.
TIMED = (
    ("render (world, camera)", "sitl.camera:Camera.render_gray"),
    ("DUT detector", "zynq.ps.detector:MarkerDetector.measure"),
    ("DUT link, twin firmware, protocol", "companion.dut_link:DutLink.exchange"),
    ("DUT link, twin firmware, protocol", "companion.dut_link:DutLink.poll"),
    ("vehicle: physics, autopilot, MAVLink out", "sitl.vehicle.vehicle:SimulatedVehicle.advance"),
    ("flight-controller client: MAVLink in", "companion.fc.pymavlink_backend.client:"
                                             "PymavlinkFlightController.poll"),
    ("gimbal", "companion.gimbal:ElectronicGimbal.level"),
    ("ground flow", "companion.ground_flow:GroundFlow.update"),
)
PHASES = (("boot, take-off, fly to the start", "companion.session:LandingSession._take_off_to"),
          ("landing loop, trigger to touchdown", "companion.session:LandingSession._control_loop"),
          ("touchdown, disarm", "companion.session:LandingSession._touch_down"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    own: dict[str, float] = defaultdict(float)
    phases: dict[str, float] = defaultdict(float)
    stack: list[float] = []  # time spent in timed callees, per open timed call
    for part, target in TIMED:
        _wrap(target, part, own, stack)
    for phase, target in PHASES:
        _wrap(target, phase, phases, None)
    tasks = plan_trials(CampaignConfig(trials=args.trials + 1, seed=args.seed, workers=1))
    run_trial(tasks[0])  # warm-up
    own.clear()
    phases.clear()
    cpu0, wall0 = time.process_time(), time.monotonic()
    results = [run_trial(task)[1] for task in tasks[1:]]
    cpu = (time.process_time() - cpu0) / args.trials
    wall = (time.monotonic() - wall0) / args.trials
    sim = sum(r.sim_s for r in results) / args.trials
    landing = sum(r.time_s for r in results if r.time_s) / args.trials
    print(f"{args.trials} trials: {cpu:.2f} s CPU ({wall:.2f} s wall) per trial, {sim:.1f} s "
          f"simulated, {landing:.1f} s of it trigger to touchdown")
    print("\nby phase:")
    for phase, _ in PHASES:
        print(f"  {phase:<42} {phases[phase] / args.trials:5.2f} s  "
              f"{100 * phases[phase] / args.trials / cpu:5.1f} %")
    print("\nby part (exclusive of the other parts):")
    rest = cpu - sum(own.values()) / args.trials
    for part, seconds in sorted([*own.items(), ("the rest (session, rig, clock, ...)",
                                                 rest * args.trials)], key=lambda kv: -kv[1]):
        print(f"  {part:<42} {seconds / args.trials:5.2f} s  "
              f"{100 * seconds / args.trials / cpu:5.1f} %")


def _wrap(target: str, label: str, totals: dict[str, float], stack: list[float] | None) -> None:
    module_name, _, qualname = target.partition(":")
    module = __import__(module_name, fromlist=["_"])
    cls_name, method = qualname.split(".")
    cls = getattr(module, cls_name)
    original = getattr(cls, method)

    @functools.wraps(original)
    def timed(*args, **kwargs):
        start = time.process_time()
        if stack is not None:
            stack.append(0.0)
        try:
            return original(*args, **kwargs)
        finally:
            spent = time.process_time() - start
            if stack is None:
                totals[label] += spent
            else:
                inner = stack.pop()
                totals[label] += spent - inner
                if stack:
                    stack[-1] += spent

    setattr(cls, method, timed)


if __name__ == "__main__":
    main()
