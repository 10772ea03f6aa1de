"""The `companion-crash` fault: the companion is killed (SIGKILL) during the descent, and the
autopilot's own failsafe must bring the vehicle down.

The trial is run by a supervisor that outlives the companion: it starts the SITL (the
built-in vehicle in its own process, or PX4), starts the companion as a child process
(`hil-landing land --fc URL`) and reads its progress; when the vehicle first comes below a
random 2-4 m it kills the child with SIGKILL, where nothing of the companion can run again
(no fail-safe, no abort). It then listens on the companion's own link, sending nothing but
its HEARTBEAT, and watches what the autopilot does by itself until it reports landed and
disarmed (or ``watch_s`` passes). Measured: how far the vehicle came down from where the
companion died, and how long that took. Positions are the autopilot's estimate, in the
pad's frame (the pad at home): within 0.1-0.3 m of the truth on PX4 SIH (docs/fidelity.md).
"""

from __future__ import annotations

import logging
import math
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from companion.campaign.starts import StartPose
from companion.clock import WallClock
from companion.faults.injectors import FaultCounts
from companion.faults.profiles import PROFILES
from companion.fc.telemetry import LandedState
from companion.result import FAILURE, LandingResult, TrajectorySample

if TYPE_CHECKING:
    from companion.rig import RigConfig

log = logging.getLogger(__name__)

COMPANION_CRASH = "companion_crash"   # the trial's reason
WATCH_S = 90.0                        # simulated seconds to wait for the autopilot to land
_STATUS = re.compile(r"t=\s*(-?[\d.]+)s alt=\s*(-?[\d.]+)m")


def kill_altitude_m(seed: int) -> float:
    """Where this trial's companion dies: the first time the vehicle is below this."""
    rng = np.random.default_rng([seed, 2, list(PROFILES).index("companion-crash")])
    return float(rng.uniform(2.0, 4.0))


def companion_command(url: str, start: StartPose, seed: int, backend: str) -> list[str]:
    return [sys.executable, "-m", "companion.cli", "land", "--fc", url,
            "--i-understand-this-flies", "--fc-backend", backend, "--seed", str(seed),
            f"--start={start.north_m:g},{start.east_m:g},{start.altitude_m:g},"
            f"{start.yaw_deg:g}", "--progress-lines"]


def fly_with_companion_crash(config: "RigConfig", start: StartPose, seed: int,
                             progress: Callable[[str], None] | None = None,
                             watch_s: float = WATCH_S) -> LandingResult:
    """One trial whose companion is killed below :func:`kill_altitude_m`."""
    from companion.launch import make_launcher

    say = progress or (lambda text: None)
    result = LandingResult(outcome=FAILURE, faults="companion-crash")
    counts = FaultCounts()
    below = kill_altitude_m(seed)
    wall0 = time.monotonic()
    with make_launcher(config.launch, config.launch_path, autopilot=config.autopilot,
                       speed_factor=config.speed_factor, seed=seed) as sitl:
        child = subprocess.Popen(companion_command(sitl.fc_url, start, seed, config.fc_backend),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                 start_new_session=True)
        try:
            killed = _kill_when_below(child, below, say)
        finally:
            if child.poll() is None:
                os.killpg(child.pid, signal.SIGKILL)
            child.wait()
        if not killed:
            result.reason = "error: the companion ended before it came below " \
                            f"{below:.2f} m: {child.stderr.read().strip()[-300:]}"
            return result
        counts.companion_crashes = 1
        say(f"companion killed below {below:.2f} m: watching the autopilot")
        _watch_failsafe(sitl.fc_url, config, result, watch_s)
    result.reason = COMPANION_CRASH
    result.fault_counts = counts.as_dict()
    result.wall_s = time.monotonic() - wall0
    return result


def _kill_when_below(child: subprocess.Popen, below_m: float,
                     say: Callable[[str], None]) -> bool:
    """Read the companion's progress; SIGKILL it the first time the landing is below
    ``below_m``. False if it ended first."""
    for line in child.stderr:
        match = _STATUS.search(line)
        if match is None:
            continue
        say(line.strip())
        if float(match.group(2)) < below_m:
            os.killpg(child.pid, signal.SIGKILL)  # the child and anything it started
            log.warning("companion killed (SIGKILL) at %s", line.strip())
            return True
    return False


def _watch_failsafe(url: str, config: "RigConfig", result: LandingResult,
                    watch_s: float) -> None:
    """Listen where the companion listened; record where the vehicle was when it died, where
    and when the autopilot brought it down."""
    from companion.fc import open_flight_controller

    clock = WallClock(config.speed_factor)
    with open_flight_controller(url, clock, backend="pymavlink") as fc:
        fc.connect(timeout_s=10.0)
        t0 = clock.now()
        died_at = None
        while clock.now() - t0 < watch_s:
            fc.poll()
            tel = fc.telemetry
            if tel.pose is not None:
                sample = TrajectorySample(clock.now() - t0, tel.pose.north_m, tel.pose.east_m,
                                          -tel.pose.down_m, tel.pose.yaw_rad)
                if died_at is None:
                    died_at = sample
                if not result.trajectory or sample.t_s - result.trajectory[-1].t_s >= 0.2:
                    result.trajectory.append(sample)
            if died_at is not None and tel.armed is False:
                break  # landed and disarmed by itself
            clock.sleep(0.02)
        tel = fc.telemetry
        result.ended_on_ground = tel.armed is False and tel.landed_state != LandedState.IN_AIR
        result.fault_to_ground_s = clock.now() - t0 if result.ended_on_ground else None
        result.sim_s = clock.now() - t0
    if died_at is not None and result.trajectory:
        last = result.trajectory[-1]
        result.end_distance_m = math.hypot(last.north_m, last.east_m)
        result.fault_drift_m = math.hypot(last.north_m - died_at.north_m,
                                          last.east_m - died_at.east_m)
