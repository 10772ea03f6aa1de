"""Short flights that show what matters to a landing, run the same way on any autopilot.

Each experiment starts from a hover (``fly_to``, then offboard/GUIDED with zero velocity) and
records, at ``SAMPLE_HZ``, both the true state (the simulator's ground truth) and the
autopilot's estimate, so the autopilot's control (how its estimate follows a command) and its
estimator (how far the truth wanders from the estimate) can be told apart:

- ``step``: a body-frame velocity (forward, right, down) or yaw-rate step held for ``HOLD_S``,
  then zero for ``RELEASE_S`` (response and stopping), at two altitudes;
- ``hover``: zero velocity for ``HOVER_S`` (the estimator's errors, which a landing must absorb);
- ``land``: the autopilot's land mode from the hand-over height (what follows the DUT's ``l:``);
- ``loss``: moving forward, then no setpoints at all (the offboard/GUIDED setpoint-loss failsafe);
- ``corrections``: small forward and right corrections at once, a sum of sines at the
  frequencies where a landing hovering at H_L corrects itself (how much of them the vehicle
  makes, and how late: a 1 m/s step does not show it);
- ``boot``: the autopilot's boot time (its ``time_boot_ms``) at the first accepted arming.

:meth:`Recorder.record` flies them all in one flight and returns a JSON-able dict; the same code
flies the built-in vehicle in lockstep, so a recording of a real SITL and a replay on the
built-in personality compare one to one (:mod:`companion.fidelity.metrics`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from companion.fc import FlightController
from companion.world_pose import WorldPose
from sitl.pose import clamp_abs

log = logging.getLogger(__name__)

SAMPLE_HZ = 25.0
HOLD_S = 4.0          # a step command held this long ...
RELEASE_S = 4.0       # ... then zero for this long
LEAD_S = 1.0          # zero before the step
LOW_M, HIGH_M = 4.0, 9.0
HOVER_S = 45.0
HANDOVER_M = 1.0      # the body's height at the DUT's `l:` (camera 0.9 m, 0.1 m below)
LAND_TIMEOUT_S = 20.0
SETTLE_S = 3.0        # before the land: the true height held this long ...
HEIGHT_GAIN_PER_S = 1.0   # ... by this much down speed per metre too high ...
HEIGHT_SPEED_M_S = 0.5    # ... at most
LOSS_MOVE_S = 3.0     # forward at 1 m/s this long, then the stream stops
LOSS_WATCH_S = 8.0

# Small corrections: an ArduCopter SITL landing hovered 10 s at H_L in a limit cycle of about
# 3 s period, its commands +/-0.1-0.2 m/s (docs/fidelity.md); each axis gets these sines, the
# right one a quarter period behind the forward one.
CORRECTION_HZ = (0.2, 0.33, 0.5)
CORRECTION_M_S = 0.06   # amplitude of each sine
CORRECTION_S = 15.0
EXPERIMENTS = ("corrections", "steps", "hover", "setpoint_loss", "land")


def experiment_names(names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` if each is one of :data:`EXPERIMENTS` (and there is one), else ValueError."""
    unknown = sorted(set(names) - set(EXPERIMENTS))
    if not names or unknown:
        raise ValueError(f"unknown experiment {', '.join(unknown) or 'none given'}; "
                         f"choose from {', '.join(EXPERIMENTS)}")
    return names


def correction_command(t_s: float) -> tuple[float, float, float, float]:
    """The body setpoint of the ``corrections`` experiment ``t_s`` after it began."""
    forward = sum(math.sin(2 * math.pi * f * t_s + i) for i, f in enumerate(CORRECTION_HZ))
    right = sum(math.sin(2 * math.pi * f * t_s + i - math.pi / 2)
                for i, f in enumerate(CORRECTION_HZ))
    return CORRECTION_M_S * forward, CORRECTION_M_S * right, 0.0, 0.0


# (name, body command: forward, right, down m/s, yaw rate rad/s, the response it is read on)
STEPS: tuple[tuple[str, tuple[float, float, float, float], str], ...] = (
    ("forward", (1.0, 0.0, 0.0, 0.0), "forward_m_s"),
    ("right", (0.0, 1.0, 0.0, 0.0), "right_m_s"),
    ("down", (0.0, 0.0, 0.5, 0.0), "down_m_s"),
    ("yaw_rate", (0.0, 0.0, 0.0, 0.5), "yaw_rate_rad_s"),
)
# Per sample: true_* from the ground truth, est_* from the autopilot's telemetry. Velocities are
# body-frame (forward, right by each source's own yaw; down), positions in the pad's frame.
_QUANTITIES = ("forward_m_s", "right_m_s", "down_m_s", "north_m", "east_m", "altitude_m",
               "yaw_rad")
COLUMNS = (["t_s", "mode", "true_yaw_rate_rad_s"] + [f"true_{q}" for q in _QUANTITIES]
           + [f"est_{q}" for q in _QUANTITIES])


def _body_velocity(vn: float, ve: float, vd: float, yaw: float) -> tuple[float, float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return vn * c + ve * s, -vn * s + ve * c, vd


class Recorder:
    """Flies the experiments on ``fc`` (connected, on the ground, disarmed); needs a SITL's
    ground truth (or the built-in vehicle's)."""

    def __init__(self, fc: FlightController, progress: Callable[[str], None] | None = None) -> None:
        self.fc = fc
        self.world = WorldPose(fc, fc.clock)
        self._progress = progress or (lambda text: None)

    def _sample(self, t_s: float) -> list | None:
        tel = self.fc.telemetry
        truth, pose, estimate = tel.ground_truth, self.world.pose(), self.world.estimate()
        if truth is None or pose is None or estimate is None or tel.velocity_ned_m_s is None:
            return None
        true_v = _body_velocity(*truth.velocity_ned_m_s, pose.yaw_rad)
        est_v = _body_velocity(*tel.velocity_ned_m_s, estimate.yaw_rad)
        row = [round(t_s, 3), tel.mode or "", round(truth.body_rates_rad_s[2], 4)]
        for velocity, p in ((true_v, pose), (est_v, estimate)):
            row += [round(v, 4) for v in (*velocity, p.north_m, p.east_m, p.altitude_m,
                                          p.yaw_rad)]
        return row

    def watch(self, seconds: float, command: Callable[[float], tuple | None],
              until: Callable[[], bool] = lambda: False, t_offset_s: float = 0.0) -> list[list]:
        """Sample rows for ``seconds`` (or until ``until()``), times from now plus
        ``t_offset_s``; ``command(t)`` gives the body setpoint to stream at ``t`` (None: leave
        the stream alone)."""
        fc, clock = self.fc, self.fc.clock
        t0 = clock.now()
        rows, next_sample = [], t0
        while clock.now() - t0 < seconds and not until():
            fc.poll()
            now = clock.now()
            setpoint = command(now - t0)
            if setpoint is not None:
                fc.send_velocity_body(*setpoint)
            if now >= next_sample:
                row = self._sample(now - t0 + t_offset_s)
                if row is not None:
                    rows.append(row)
                next_sample += 1.0 / SAMPLE_HZ
            clock.sleep(0.01)
        return rows

    def hover_at(self, altitude_m: float) -> None:
        """Hover at about ``altitude_m`` true height (the ground truth's, as a landing's
        rangefinder sees it). The autopilot flies to a height on its own estimate, and PX4
        SIH's was up to 0.75 m high near the ground: told 1 m, it sat on the ground
        (docs/fidelity.md). So the target is moved by the estimate's error as it is now."""
        est, true = self.world.estimate(), self.world.pose()
        error_m = 0.0 if est is None or true is None else est.altitude_m - true.altitude_m
        self.fc.fly_to(0.0, 0.0, altitude_m + error_m, 0.0, timeout_s=40.0)
        self.fc.start_offboard()

    def _hold_true_height(self, altitude_m: float) -> Callable[[float], tuple]:
        """A command for :meth:`watch`: no horizontal motion, and the true height held at
        ``altitude_m`` (the estimate's keeps moving: PX4 SIH's by 0.3 m in 5 s near the
        ground)."""
        def command(t_s: float) -> tuple[float, float, float, float]:
            true = self.world.pose()
            if true is None:
                return (0.0, 0.0, 0.0, 0.0)
            down = HEIGHT_GAIN_PER_S * (true.altitude_m - altitude_m)
            return (0.0, 0.0, clamp_abs(down, HEIGHT_SPEED_M_S), 0.0)
        return command

    def record(self, only: tuple[str, ...] = EXPERIMENTS) -> dict:
        """Fly the experiments (``only`` these of :data:`EXPERIMENTS`); the recording."""
        experiment_names(only)
        fc = self.fc
        fc.wait_ready(timeout_s=120.0)
        if self.world.anchor() != "ground_truth":
            raise ValueError("fidelity experiments need a simulator's ground truth; "
                             f"the autopilot on {fc.autopilot} sends none")
        fc.arm(timeout_s=60.0)
        # The autopilot's own clock says how long after its boot it armed, however late we
        # connected.
        boot = {"armed_s": round(fc.telemetry.boot_time_s or math.nan, 2)}
        self._progress(f"armed {boot['armed_s']} s after boot")
        fc.takeoff(LOW_M)
        experiments: dict[str, dict] = {}
        for name in EXPERIMENTS:  # in this order, whichever were asked for
            if name in only:
                getattr(self, f"_{name}")(experiments)
        return {"autopilot": fc.autopilot, "boot": boot, "sample_hz": SAMPLE_HZ,
                "columns": COLUMNS, "experiments": experiments}

    def _steps(self, experiments: dict[str, dict]) -> None:
        for altitude in (LOW_M, HIGH_M):
            for name, setpoint, response in STEPS:
                key = f"{name}_at_{altitude:g}m"
                self._progress(f"step {key}")
                self.hover_at(altitude)
                rows = self.watch(LEAD_S + HOLD_S + RELEASE_S, lambda t, sp=setpoint: (
                    sp if LEAD_S <= t < LEAD_S + HOLD_S else (0.0, 0.0, 0.0, 0.0)))
                experiments[key] = {"kind": "step", "command": list(setpoint),
                                    "response": response, "step_at_s": LEAD_S,
                                    "release_at_s": LEAD_S + HOLD_S, "rows": rows}

    def _corrections(self, experiments: dict[str, dict]) -> None:
        self._progress("small corrections")
        self.hover_at(LOW_M)
        rows = self.watch(LEAD_S + CORRECTION_S, lambda t: (
            correction_command(t - LEAD_S) if t >= LEAD_S else (0.0, 0.0, 0.0, 0.0)))
        experiments["corrections"] = {"kind": "corrections", "start_at_s": LEAD_S, "rows": rows}

    def _hover(self, experiments: dict[str, dict]) -> None:
        self._progress(f"hover {HOVER_S:g} s")
        self.hover_at(HIGH_M)  # high: an estimator's vertical error may carry it metres
        experiments["hover"] = {"kind": "hover", "rows": self.watch(
            HOVER_S, lambda t: (0.0, 0.0, 0.0, 0.0))}

    def _setpoint_loss(self, experiments: dict[str, dict]) -> None:
        fc = self.fc
        self._progress("setpoint loss")
        # High: PX4's failsafe descends at 0.7 m/s, and from 4 m it reached the ground within the
        # watch, where its estimate once put it 0.44 m up; the land experiment after it then
        # found PX4 stuck in OFFBOARD on the ground, 4.7 m from its target (docs/fidelity.md).
        self.hover_at(HIGH_M)
        moving = self.watch(LOSS_MOVE_S, lambda t: (1.0, 0.0, 0.0, 0.0))
        fc.stop_setpoint_stream()
        lost = self.watch(LOSS_WATCH_S, lambda t: None, t_offset_s=LOSS_MOVE_S)
        experiments["setpoint_loss"] = {"kind": "loss", "stream_stopped_at_s": LOSS_MOVE_S,
                                        "rows": moving + lost}

    def _land(self, experiments: dict[str, dict]) -> None:
        fc = self.fc
        self._progress("land from the hand-over height")
        self.hover_at(HANDOVER_M)
        self.watch(SETTLE_S, self._hold_true_height(HANDOVER_M))
        # Times from the command, not from its confirmation: the autopilot descends from the
        # moment it switches, and PX4's HEARTBEAT, which confirms it, comes once a second.
        commanded_s, at_command = fc.clock.now(), self._sample(0.0)
        fc.land()
        rows = self.watch(LAND_TIMEOUT_S, lambda t: None, until=lambda: fc.telemetry.armed is False,
                          t_offset_s=fc.clock.now() - commanded_s)
        experiments["land"] = {"kind": "land",
                               "rows": ([at_command] if at_command else []) + rows}
