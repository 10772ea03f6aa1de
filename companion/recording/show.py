"""`hil-landing show DIR`: a recorded landing as one picture (docs/recording.md).

Four panels from the recording's own files: the track over the pad seen from above, the altitude
the DUT was told, the true error of the centre of mass from the pad's centre in the pad's frame,
and the DUT's setpoints; the moment of `l:` is marked on each. The pad is at the world's origin,
heading north (sitl/world.py's defaults, as the rig flies it).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from companion.recording.recording import SERIAL_CAPTURE
from companion.recording.replay import recorded_replies


def _frames(folder: Path) -> dict[str, np.ndarray]:
    with (folder / "frames.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    if not rows:
        raise ValueError(f"{folder}: frames.csv holds no frames")
    return {key: np.array([float(row[key]) for row in rows])
            for key in ("t_s", "north_m", "east_m", "down_m", "yaw_rad", "altitude_sent_m")}


def _setpoints(folder: Path) -> tuple[np.ndarray, float | None]:
    """(t, vx, vy, vz, yaw rate) rows of the DUT's replies, and when it said `l:`."""
    with (folder / SERIAL_CAPTURE).open("rb") as stream:
        replies = list(recorded_replies(stream))
    rows = [(t, r.vx_m_s, r.vy_m_s, r.vz_m_s, r.yaw_rate_deg_s) for t, r in replies if not r.land]
    land_s = next((t for t, r in replies if r.land), None)
    return np.array(rows, dtype=float).reshape(-1, 5), land_s


def draw(folder: str | Path, out: str | Path | None = None) -> Path:
    """Draw the recording in ``folder`` into ``out`` (default DIR/landing.png); its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    if not (folder / "frames.csv").is_file() or not (folder / SERIAL_CAPTURE).is_file():
        raise ValueError(f"{folder} is not a recording (no frames.csv and serial.cap; "
                         "`land --record DIR` makes one)")
    f = _frames(folder)
    setpoints, land_s = _setpoints(folder)
    t = f["t_s"]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    track, height, errors, commands = axes.flat

    track.plot(f["east_m"], f["north_m"], lw=1)
    track.plot(f["east_m"][0], f["north_m"][0], "o", label="first frame")
    track.add_patch(plt.Circle((0, 0), 0.5, fill=False, color="k", lw=0.8))
    track.plot(0, 0, "k+", ms=12, label="pad centre")
    track.set(xlabel="east (m)", ylabel="north (m)", title="track over the pad", aspect="equal")
    track.legend(loc="best", fontsize=8)

    height.plot(t, f["altitude_sent_m"], lw=1, label="altitude sent (a:)")
    height.plot(t, -f["down_m"], lw=1, alpha=0.7, label="camera pose altitude")
    # the rangefinder's outliers (seeded, for the DUT's filter to reject) would flatten the rest
    height.set(xlabel="t (s)", ylabel="m", title="altitude",
               ylim=(0.0, 1.2 * max(float(np.max(-f["down_m"])), 1.0)))
    height.legend(fontsize=8)

    errors.plot(t, f["north_m"], lw=1, label="x (pad frame, m)")
    errors.plot(t, f["east_m"], lw=1, label="y (m)")
    errors.plot(t, [math.remainder(y, 2 * math.pi) for y in f["yaw_rad"]], lw=1,
                label="heading (rad)")
    errors.axhline(0, color="k", lw=0.5)
    errors.set(xlabel="t (s)", title="error from the pad (rendered pose)")
    errors.legend(fontsize=8)

    if len(setpoints):
        for column, label in ((1, "vx"), (2, "vy"), (3, "vz")):
            commands.plot(setpoints[:, 0], setpoints[:, column], lw=1, label=f"{label} (m/s)")
        commands.plot(setpoints[:, 0], setpoints[:, 4] / 10, lw=1, label="yaw rate (10 deg/s)")
    commands.set(xlabel="t (s)", title="DUT setpoints (v:, y:)")
    commands.legend(fontsize=8)

    if land_s is not None:
        for ax in (height, errors, commands):
            ax.axvline(land_s, color="r", ls="--", lw=1)
            ax.text(land_s, ax.get_ylim()[1], " l:", color="r", va="top")
    path = Path(out) if out is not None else folder / "landing.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
