"""What a recorded landing did while it hovered at H_L: how much of the DUT's horizontal command
the vehicle really made (least squares at the best lag) and what was left, and, from the tlog
of a SITL with ground truth, how far off the autopilot's velocity estimate was.

    python benchmarks/hover_analysis.py CAMPAIGN/recordings/trial_*

Recordings from `land --record DIR` or `campaign --record` (docs/recording.md); the share,
the lag, what is left and the estimate's error in docs/real_autopilots.md, "What limits PX4 at
H_L", are this script's output.
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np
from pymavlink import mavutil

from companion.recording.show import _setpoints

HOVER_BELOW_M = 1.3  # centre of mass, metres: at H_L (0.9 m camera height) and around it


def command_share(folder: Path) -> str:
    with open(folder / "frames.csv", newline="") as frames:
        rows = list(csv.DictReader(frames))
    f = {k: np.array([float(r[k]) for r in rows])
         for k in ("t_s", "north_m", "east_m", "down_m", "yaw_rad")}
    setpoints, land_s = _setpoints(folder)
    t, c, s = f["t_s"], np.cos(f["yaw_rad"]), np.sin(f["yaw_rad"])
    vn, ve = np.gradient(f["north_m"], t), np.gradient(f["east_m"], t)
    low = np.where((-f["down_m"] < HOVER_BELOW_M) & (t < (land_s or math.inf)))[0]
    if len(low) < 10:
        return "no hover at H_L"
    span = slice(low[0], low[-1])
    true = np.concatenate([(vn * c + ve * s)[span], (-vn * s + ve * c)[span]])
    best = None
    for lag in np.arange(0.0, 2.01, 0.05):
        cmd = np.concatenate([np.interp(t[span] - lag, setpoints[:, 0], setpoints[:, k])
                              for k in (1, 2)])
        share = (cmd @ true) / (cmd @ cmd)
        left = math.sqrt(((true - share * cmd) ** 2).mean())
        if best is None or left < best[0]:
            best = (left, lag, share)
    return (f"hover {t[span][-1] - t[span][0]:.1f} s; true velocity {best[2]:.2f} of the command, "
            f"{best[1]:.2f} s late, {best[0]:.3f} m/s rms left")


def estimate_error(tlog: Path) -> str:
    link = mavutil.mavlink_connection(str(tlog))
    truth, estimate = [], []
    while (msg := link.recv_match(type=["HIL_STATE_QUATERNION", "LOCAL_POSITION_NED"])):
        if msg.get_type() == "HIL_STATE_QUATERNION":
            truth.append((msg._timestamp, msg.vx / 100, msg.vy / 100, msg.alt / 1000))
        else:
            estimate.append((msg._timestamp, msg.vx, msg.vy))
    if len(truth) < 10 or len(estimate) < 10:
        return "no ground truth in the tlog"
    truth, estimate = np.array(truth), np.array(estimate)
    height = truth[:, 3] - truth[min(5, len(truth) - 1), 3]  # above where it stood
    top = int(np.argmax(height))
    low = top + np.where(height[top:] < HOVER_BELOW_M)[0]
    if len(low) < 10:
        return "no hover at H_L in the tlog"
    t = np.arange(truth[low[0], 0], truth[low[-1], 0], 0.05)
    error = [np.interp(t, estimate[:, 0], estimate[:, k]) - np.interp(t, truth[:, 0], truth[:, k])
             for k in (1, 2)]
    return "velocity estimate off %.3f / %.3f m/s rms (north / east)" % tuple(
        math.sqrt((e ** 2).mean()) for e in error)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    for folder in parser.parse_args().recordings:
        tlog = folder / "mavlink.tlog"
        print(f"{folder}: {command_share(folder)}"
              + (f"; {estimate_error(tlog)}" if tlog.exists() else ""))


if __name__ == "__main__":
    main()
