"""The result of one landing trial, as `hil-landing land` prints it and a campaign records it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SUCCESS = "success"
FAILURE = "failure"

# Failure reasons a trial can end with (the campaign's `reason` column).
PAD_LOST = "pad_lost"
TIMEOUT = "timeout"
GEOFENCE = "geofence"
CRASH = "crash"
LINK_LOST = "link_lost"
OFF_PAD = "off_pad"  # landed and disarmed, but outside the pad's ring: not a landing on the pad


@dataclass(frozen=True, slots=True)
class TrajectorySample:
    t_s: float
    north_m: float
    east_m: float
    altitude_m: float
    yaw_rad: float


def latency_stats(samples_ms: list[float]) -> dict[str, float | None]:
    """Median and 99th percentile of wall-clock latencies in milliseconds (None when empty)."""
    if not samples_ms:
        return {"median": None, "p99": None}
    values = np.asarray(samples_ms, dtype=float)
    return {"median": round(float(np.median(values)), 3),
            "p99": round(float(np.percentile(values, 99)), 3)}


@dataclass(slots=True)
class LandingResult:
    """What one trial produced. Errors are the vehicle's final pose in the pad's frame."""

    outcome: str
    reason: str | None = None
    time_s: float | None = None          # from trigger (T111 acknowledged) to touchdown, sim time
    error_x_m: float | None = None
    error_y_m: float | None = None
    error_theta_rad: float | None = None
    setpoints: int = 0
    bad_messages: int = 0
    watchdog_trips: int = 0
    sim_s: float = 0.0                   # simulated (or flown) seconds of the whole trial
    wall_s: float = 0.0
    frame_to_setpoint_ms: list[float] = field(default_factory=list)
    setpoint_to_mavlink_ms: list[float] = field(default_factory=list)
    telemetry_age_ms: list[float] = field(default_factory=list)  # world from telemetry only
    trajectory: list[TrajectorySample] = field(default_factory=list)
    # What the world and the errors above follow: "ground_truth" (the built-in vehicle, a
    # SITL's ground truth) or "estimate" (the autopilot's, a real flight controller).
    pose_source: str | None = None
    # (x, y, theta) in the pad's frame, like the errors above: of the true pose when the DUT
    # said `l:` (what the autopilot's own land then adds is the difference), and of the
    # autopilot's estimate at touchdown (where it believes it landed).
    handover_error: tuple[float, float, float] | None = None
    estimate_error: tuple[float, float, float] | None = None
    # The fault profiles of the trial ("a+b", "" for none) and what they did (companion/faults).
    faults: str = ""
    fault_counts: dict[str, int] = field(default_factory=dict)
    # How the trial left the vehicle: on the ground and disarmed (None: not known, e.g. the
    # rig never flew), and how far its last known position is from the pad, horizontally.
    ended_on_ground: bool | None = None
    end_distance_m: float | None = None
    dut_retriggers: int = 0  # times the DUT fell silent and was triggered again
    # Times the trial was flown again on a freshly started SITL because the rig failed before
    # the DUT was triggered (a take-off that never climbed): no landing had been tried.
    rig_retries: int = 0
    # How far (horizontally) the vehicle came down from where a crash fault struck.
    fault_drift_m: float | None = None
    fault_to_ground_s: float | None = None  # and how long the autopilot took to land, disarmed

    @property
    def succeeded(self) -> bool:
        return self.outcome == SUCCESS

    def to_json_dict(self) -> dict:
        """The one-line JSON of `hil-landing land` (keys fixed by issue 6)."""
        return {
            "outcome": self.outcome,
            "reason": self.reason,
            "time_s": _rounded(self.time_s),
            "error": {"x": _rounded(self.error_x_m), "y": _rounded(self.error_y_m),
                      "theta": _rounded(self.error_theta_rad)},
            "setpoints": self.setpoints,
            "bad_messages": self.bad_messages,
            "watchdog_trips": self.watchdog_trips,
            "latency_ms": {
                "frame_to_setpoint": latency_stats(self.frame_to_setpoint_ms),
                "setpoint_to_mavlink": latency_stats(self.setpoint_to_mavlink_ms),
                "telemetry_age": latency_stats(self.telemetry_age_ms),
            },
            "sim_s": _rounded(self.sim_s),
            "wall_s": _rounded(self.wall_s),
            "pose_source": self.pose_source,
            "error_at_handover": _error_dict(self.handover_error),
            "error_estimate": _error_dict(self.estimate_error),
            "faults": {"profiles": self.faults.split("+") if self.faults else [],
                       "counts": self.fault_counts},
            "ended_on_ground": self.ended_on_ground,
            "dut_retriggers": self.dut_retriggers,
            "rig_retries": self.rig_retries,
            "end_distance_m": _rounded(self.end_distance_m),
            "fault_drift_m": _rounded(self.fault_drift_m),
            "fault_to_ground_s": _rounded(self.fault_to_ground_s),
        }


def _error_dict(error: tuple[float, float, float] | None) -> dict[str, float | None]:
    x, y, theta = (None, None, None) if error is None else error
    return {"x": _rounded(x), "y": _rounded(y), "theta": _rounded(theta)}


def _rounded(value: float | None, digits: int = 4) -> float | None:
    return None if value is None else round(float(value), digits)
