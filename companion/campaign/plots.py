"""The campaign's figures (matplotlib, PNG): start points (the paper's Fig. 3), trajectories,
final errors with the ring's inner radius."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from companion.campaign.records import TrialRow  # noqa: E402
from companion.result import TrajectorySample  # noqa: E402

RING_INNER_RADIUS_M = 0.70  # the paper's marker: the scale its accuracy table compares with

STARTS_PNG = "starts.png"
TRAJECTORIES_PNG = "trajectories.png"
ERRORS_PNG = "errors.png"


def plot_starts(rows: Sequence[TrialRow], out: Path) -> None:
    fig = plt.figure(figsize=(10, 4.6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    ok = np.array([r.succeeded for r in rows], dtype=bool)
    x = np.array([r.start_x_m for r in rows])
    y = np.array([r.start_y_m for r in rows])
    alt = np.array([r.start_alt_m for r in rows])
    for mask, colour, label in ((ok, "tab:blue", "start (landed)"), (~ok, "tab:orange", "start (failed)")):
        if mask.any():
            # Plot east on the horizontal axis and north up, as a map reads.
            ax3.scatter(y[mask], x[mask], alt[mask], c=colour, s=12, label=label)
            ax2.scatter(y[mask], x[mask], c=colour, s=12, label=label)
    ax3.scatter([0], [0], [0], c="red", s=40, marker="*", label="pad centre")
    ax3.set_xlabel("east [m]"); ax3.set_ylabel("north [m]"); ax3.set_zlabel("altitude [m]")
    ax3.set_title("(a) start points")
    ax2.add_patch(plt.Circle((0, 0), RING_INNER_RADIUS_M, fill=False, color="red"))
    ax2.scatter([0], [0], c="red", s=40, marker="*", label="pad centre")
    ax2.set_aspect("equal")
    ax2.set_xlabel("east [m]"); ax2.set_ylabel("north [m]")
    ax2.set_title("(b) projection on the pad's XY plane")
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_trajectories(trajectories: dict[int, list[TrajectorySample]], out: Path) -> None:
    fig, (ax_xy, ax_alt) = plt.subplots(1, 2, figsize=(11, 4.6))
    for samples in trajectories.values():
        if not samples:
            continue
        t = np.array([s.t_s for s in samples])
        ax_xy.plot([s.east_m for s in samples], [s.north_m for s in samples], lw=0.7, alpha=0.7)
        ax_alt.plot(t - t[0], [s.altitude_m for s in samples], lw=0.7, alpha=0.7)
    ax_xy.add_patch(plt.Circle((0, 0), RING_INNER_RADIUS_M, fill=False, color="red"))
    ax_xy.scatter([0], [0], c="red", s=40, marker="*")
    ax_xy.set_aspect("equal")
    ax_xy.set_xlabel("east [m]"); ax_xy.set_ylabel("north [m]")
    ax_xy.set_title("trajectories from trigger to touchdown (XY)")
    ax_xy.grid(True, alpha=0.3)
    ax_alt.set_xlabel("time since trigger [s]"); ax_alt.set_ylabel("altitude [m]")
    ax_alt.set_title("altitude over time")
    ax_alt.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)


def plot_errors(rows: Sequence[TrialRow], out: Path) -> None:
    ok = [r for r in rows if r.succeeded]
    ex = np.array([r.error_x_m for r in ok])
    ey = np.array([r.error_y_m for r in ok])
    eth = np.degrees(np.array([r.error_theta_rad for r in ok]))
    fig, (ax_full, ax_zoom, ax_th) = plt.subplots(1, 3, figsize=(13, 4.3))
    for ax in (ax_full, ax_zoom):
        ax.scatter(ey, ex, s=10, c="tab:blue")
        ax.add_patch(plt.Circle((0, 0), RING_INNER_RADIUS_M, fill=False, color="red",
                                label="ring inner radius (0.70 m)"))
        ax.axhline(0, color="grey", lw=0.5); ax.axvline(0, color="grey", lw=0.5)
        ax.set_aspect("equal")
        ax.set_xlabel("y error, to the pad's right [m]")
        ax.set_ylabel("x error, along the pad's heading [m]")
        ax.grid(True, alpha=0.3)
    ax_full.set_xlim(-1, 1); ax_full.set_ylim(-1, 1)
    ax_full.set_title("final position error")
    ax_full.legend(loc="upper right", fontsize=8)
    span = max(0.05, float(np.max(np.abs(np.concatenate([ex, ey])))) * 1.2) if ok else 0.1
    ax_zoom.set_xlim(-span, span); ax_zoom.set_ylim(-span, span)
    ax_zoom.set_title("zoomed")
    ax_th.hist(eth, bins=20, color="tab:blue")
    ax_th.set_xlabel("final heading error [deg]"); ax_th.set_ylabel("trials")
    ax_th.set_title("final heading error")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
