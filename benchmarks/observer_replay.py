"""Replay the client's velocity-bias observer offline on recorded SITL landings, against the
simulator's ground truth, at H_L.

    python benchmarks/observer_replay.py CAMPAIGN/recordings/trial_*

Recordings from `campaign --px4 PATH --record` (docs/recording.md): the tlog holds the
autopilot's velocity estimates (LOCAL_POSITION_NED), the camera's measurements as the client sent
them (its own OPTICAL_FLOW_RAD; PX4 streams one of its own too, which is skipped) and PX4's truth
(HIL_STATE_QUATERNION). The observer of companion/fc/bias.py is fed them in order, as the client
was, and what it leaves of the estimate's error is compared with the truth, over the frames the
DUT got with the centre of mass 0.5-1.3 m up. Prints, per axis north / east in m/s rms: the
estimate's error, what the correction leaves, that low-passed 0.8 s (about what PX4's velocity
loop makes of it), the least a correction held from one measurement to the next leaves, and one
measurement's own error. docs/real_autopilots.md, "How often the camera measures", is its output.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from companion.fc.bias import GroundVelocity, VelocityBiasObserver
from companion.fc.telemetry import Telemetry
from sitl.pose import Pose

HOVER_M = (0.5, 1.3)  # centre of mass above the ground: at H_L (0.9 m camera height)
AUTOPILOT_SYSTEM = 1  # PX4's own OPTICAL_FLOW_RAD stream comes from it
LOOP_TAU_S = 0.8      # PX4's velocity response (docs/fidelity.md: 63 % in about 0.9 s)


@dataclass
class Landing:
    estimates: np.ndarray              # t, north, east, down, vn, ve, vd (clock time)
    measurements: list[GroundVelocity]
    truth: np.ndarray                  # t, vn, ve, height of the centre of mass
    frames_s: tuple[float, float]      # the first and last frame the DUT got


def load(folder: Path) -> Landing:
    with open(folder / "frames.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    frame_t = np.array([float(r["t_s"]) for r in rows])
    frame_t += np.median([float(r["dut_time_s"]) for r in rows] - frame_t)  # to clock time
    frame_up = -np.array([float(r["down_m"]) for r in rows])
    link = mavutil.mavlink_connection(str(folder / "mavlink.tlog"), dialect="common")
    estimates, sent, truth, yaw, offset = [], [], [], 0.0, None
    while (msg := link.recv_match()) is not None:
        kind = msg.get_type()
        if kind == "ATTITUDE":
            yaw = msg.yaw
        elif kind == "LOCAL_POSITION_NED":
            estimates.append((msg._timestamp, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz))
        elif kind == "HIL_STATE_QUATERNION":
            truth.append((msg._timestamp, msg.vx / 100.0, msg.vy / 100.0))
        elif (kind == "OPTICAL_FLOW_RAD" and msg.get_srcSystem() != AUTOPILOT_SYSTEM
              and msg.quality > 0 and msg.integration_time_us > 0):
            # the client's stamp is its clock's time: the tlog's stamp less that aligns the rest
            offset = msg._timestamp - msg.time_usec / 1e6 if offset is None else offset
            sent.append((msg, yaw))
    if offset is None or not truth:
        raise SystemExit(f"{folder}: needs the client's OPTICAL_FLOW_RAD and PX4's "
                         f"HIL_STATE_QUATERNION in its tlog")
    est = np.array(estimates)
    est[:, 0] -= offset
    tru = np.array(truth)
    tru[:, 0] -= offset
    tru = tru[(tru[:, 0] >= frame_t[0]) & (tru[:, 0] <= frame_t[-1])]
    tru = np.column_stack([tru, np.interp(tru[:, 0], frame_t, frame_up)])
    return Landing(est, [_measurement(msg, yaw, frame_t, frame_up) for msg, yaw in sent], tru,
                   (frame_t[0], frame_t[-1]))


def _measurement(msg, yaw: float, frame_t: np.ndarray, frame_up: np.ndarray) -> GroundVelocity:
    """The ground velocity the client measured, back from the OPTICAL_FLOW_RAD it became
    (companion/fc/optical_flow.py), scaled by the true height it was taken at."""
    to_s, span_s = msg.time_usec / 1e6, msg.integration_time_us / 1e6
    height = float(np.interp(to_s - span_s / 2, frame_t, frame_up))
    forward, right = msg.integrated_y * height / span_s, -msg.integrated_x * height / span_s
    c, s = math.cos(yaw), math.sin(yaw)
    return GroundVelocity(to_s - span_s, to_s, forward * c - right * s, forward * s + right * c,
                          height, msg.quality / 255)


def replay(landing: Landing) -> dict[str, np.ndarray]:
    """Per estimate at H_L: its error, what the observer left of it, the truth's error held
    from the last measurement; and each measurement's own error there."""
    t_true, vn, ve, up = landing.truth.T
    observer = VelocityBiasObserver()
    events = sorted([(row[0], 0, row) for row in landing.estimates]
                    + [(m.to_s, 1, m) for m in landing.measurements], key=lambda e: e[:2])

    def error_at(times: np.ndarray) -> np.ndarray:
        est = landing.estimates
        return np.column_stack([np.interp(times, est[:, 0], est[:, 4]) - np.interp(times, t_true, vn),
                                np.interp(times, est[:, 0], est[:, 5]) - np.interp(times, t_true, ve)])

    raw, left, held, measured = [], [], [], []
    last_true = None
    first, last = landing.frames_s
    for t, is_measurement, item in events:
        if is_measurement:
            observer.update_ground_velocity(item)
            span = np.linspace(item.from_s, item.to_s, 9)
            last_true = error_at(span).mean(axis=0)
            if HOVER_M[0] < item.height_m < HOVER_M[1]:
                inside = landing.estimates[(landing.estimates[:, 0] >= item.from_s)
                                           & (landing.estimates[:, 0] <= item.to_s)]
                if len(inside):
                    said = inside[:, 4:6].mean(axis=0) - (item.north_m_s, item.east_m_s)
                    measured.append(said - last_true)
            continue
        _, north, east, down, v_n, v_e, v_d = item
        observer.update(Telemetry(pose=Pose(north, east, down), position_time_s=t,
                                  velocity_ned_m_s=(v_n, v_e, v_d)))
        if not (first < t < last and HOVER_M[0] < np.interp(t, t_true, up) < HOVER_M[1]):
            continue
        error = error_at(np.array([t]))[0]
        raw.append((t, *error))
        left.append(error - observer.bias_ned[:2])
        if last_true is not None:
            held.append(error - last_true)
    return {"raw": np.array(raw).reshape(-1, 3), "left": np.array(left).reshape(-1, 2),
            "held": np.array(held).reshape(-1, 2), "measured": np.array(measured).reshape(-1, 2)}


def _low_passed(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    out = np.zeros_like(values)
    for i in range(1, len(values)):
        dt = times[i] - times[i - 1]
        gain = dt / (LOOP_TAU_S + dt) if dt < 0.5 else 1.0  # a gap: another hover
        out[i] = out[i - 1] + gain * (values[i] - out[i - 1])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    args = parser.parse_args()
    parts = [replay(load(folder)) for folder in args.recordings]
    joined = {key: np.vstack([p[key] for p in parts]) for key in parts[0]}
    low = np.vstack([_low_passed(p["raw"][:, 0], p["left"]) for p in parts])

    def rms(values: np.ndarray) -> str:
        n, e = np.sqrt(np.mean(np.square(values), axis=0))
        return f"{n:.3f} / {e:.3f}"

    seconds = sum(len(p["raw"]) for p in parts) / max(1, len(args.recordings))
    print(f"{len(args.recordings)} landings at H_L, {len(joined['raw'])} estimates "
          f"(about {seconds:.0f} a landing), {len(joined['measured'])} measurements; "
          "m/s rms, north / east:")
    print(f"  the autopilot's velocity estimate off the truth   {rms(joined['raw'][:, 1:])}")
    print(f"  the same after the client's correction            {rms(joined['left'])}")
    print(f"  the same, low-passed {LOOP_TAU_S} s                         {rms(low)}")
    print(f"  the true error held from measurement to next      {rms(joined['held'])}")
    print(f"  one measurement off the truth                     {rms(joined['measured'])}")


if __name__ == "__main__":
    main()
