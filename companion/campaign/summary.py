"""Campaign statistics: the paper's three tables as numbers (`summary.json`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from companion.campaign.records import TrialRow
from companion.faults import COUNT_NAMES, PROFILES


def error_stats(values: Sequence[float]) -> dict[str, float | None]:
    """MSE, RMSE and mean absolute value (the paper reports "MSE"; we give all three)."""
    if not values:
        return {"mse": None, "rmse": None, "mean_abs": None}
    v = np.asarray(values, dtype=float)
    mse = float(np.mean(v * v))
    return {"mse": mse, "rmse": math.sqrt(mse), "mean_abs": float(np.mean(np.abs(v)))}


def time_stats(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "median": None, "max": None, "min": None}
    v = np.asarray(values, dtype=float)
    return {"mean": float(np.mean(v)), "median": float(np.median(v)),
            "max": float(np.max(v)), "min": float(np.min(v))}


def summarize(rows: Sequence[TrialRow], wall_s: float) -> dict:
    """The `summary.json` object (keys fixed by issue 7); errors over successful trials only."""
    ok = [r for r in rows if r.succeeded]
    return {
        "trials": len(rows),
        "success": len(ok),
        "failure": len(rows) - len(ok),
        "error": {
            "x": error_stats([r.error_x_m for r in ok]),
            "y": error_stats([r.error_y_m for r in ok]),
            "theta": error_stats([r.error_theta_rad for r in ok]),
        },
        # The true error when the DUT handed over (`l:`), before the autopilot's own land:
        # what the camera loop achieved. NaN rows (no hand-over recorded) are left out.
        "error_at_handover": {
            "x": error_stats(_finite(r.handover_error_x_m for r in ok)),
            "y": error_stats(_finite(r.handover_error_y_m for r in ok)),
            "theta": error_stats(_finite(r.handover_error_theta_rad for r in ok)),
        },
        "pose_source": sorted({r.pose_source for r in rows if r.pose_source}),
        "time_s": time_stats([r.time_s for r in ok]),
        "wall_s": wall_s,
        "sim_s": float(sum(r.sim_s for r in rows)),
        "faults": fault_totals(rows),
    }


def fault_totals(rows: Sequence[TrialRow]) -> dict:
    """The fault profiles of the trials and what they did, summed (companion/faults)."""
    profiles = sorted({p for r in rows if r.faults for p in r.faults.split("+")},
                      key=list(PROFILES).index)
    totals = {name: sum(getattr(r, name) for r in rows) for name in COUNT_NAMES}
    return {"profiles": profiles, "totals": totals}


def _finite(values) -> list[float]:
    return [v for v in values if math.isfinite(v)]


def failure_reasons(rows: Sequence[TrialRow]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for row in rows:
        if not row.succeeded:
            counts[row.reason or "unknown"] = counts.get(row.reason or "unknown", 0) + 1
    return counts
