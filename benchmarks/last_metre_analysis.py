"""How far recorded landings moved in the blind last metre, against how fast they still moved
when the DUT handed over.

    python benchmarks/last_metre_analysis.py CAMPAIGN/recordings/trial_*

Recordings from `campaign --record` (docs/recording.md). Per trial: the true velocity at `l:`
(a straight line through the true positions of the last ``SPAN_S`` of frames.csv, in the pad's
frame: x north, y east), and what the last metre added to the error (the error at contact less
the one at `l:`, from result.json). Then, per axis, the time that velocity is carried for (the
least-squares slope of what was added on the velocity at `l:`), how much of what was added it
explains, and the rms of each. docs/real_autopilots.md, "The hand-over's own motion", is this
script's output.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

SPAN_S = 0.3  # of the last frames before `l:`: longer blurs a motion that was just starting


def velocity_at_handover(folder: Path) -> tuple[float, float] | None:
    """The true (north, east) velocity over the last ``SPAN_S`` of frames, m/s."""
    with open(folder / "frames.csv", newline="") as frames:
        rows = list(csv.DictReader(frames))
    if len(rows) < 3:
        return None
    t = np.array([float(r["t_s"]) for r in rows])
    last = t >= t[-1] - SPAN_S
    if last.sum() < 3:
        return None
    return tuple(float(np.polyfit(t[last], np.array([float(r[k]) for r in rows])[last], 1)[0])
                 for k in ("north_m", "east_m"))


def added_in_the_last_metre(folder: Path) -> tuple[float, float] | None:
    """Contact error less the error at `l:` (x, y in the pad's frame), m."""
    result = json.loads((folder / "result.json").read_text())
    at_l, contact = result.get("error_at_handover"), result.get("error")
    if result.get("outcome") != "success" or not at_l or not contact:
        return None
    return contact["x"] - at_l["x"], contact["y"] - at_l["y"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("recordings", nargs="+", type=Path)
    folders = parser.parse_args().recordings
    velocities, added = [], []
    for folder in folders:
        velocity, moved = velocity_at_handover(folder), added_in_the_last_metre(folder)
        if velocity is None or moved is None:
            print(f"{folder.name}: no landing to read")
            continue
        velocities.append(velocity)
        added.append(moved)
        print(f"{folder.name}: velocity at l: {velocity[0]:+.3f} / {velocity[1]:+.3f} m/s, "
              f"the last metre added {moved[0]:+.3f} / {moved[1]:+.3f} m")
    if len(added) < 2:
        return
    v, d = np.array(velocities), np.array(added)
    for axis, name in enumerate("xy"):
        carried_s = float(v[:, axis] @ d[:, axis] / (v[:, axis] @ v[:, axis]))
        left = d[:, axis] - carried_s * v[:, axis]
        explained = 1.0 - float(left @ left) / float(d[:, axis] @ d[:, axis])
        print(f"{name}: velocity at l: {math.sqrt((v[:, axis] ** 2).mean()):.3f} m/s rms, "
              f"added {math.sqrt((d[:, axis] ** 2).mean()):.3f} m rms; carried for "
              f"{carried_s:.2f} s, which explains {100 * explained:.0f} % of it "
              f"({math.sqrt((left ** 2).mean()):.3f} m rms left)")


if __name__ == "__main__":
    main()
