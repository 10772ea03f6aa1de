"""`campaign --fault-matrix`: the same campaign once per fault profile, and one table of them.

Each profile's campaign is an ordinary campaign folder under the matrix's (``none/``,
``serial-noise/``, ..., ``mild/``), so each has its own trials.csv, report and ``--resume``;
``fault_matrix.md`` and ``fault_matrix.json`` put them side by side: how often it still lands,
how far off, how long, whether every trial ended safely (on the ground, disarmed, inside the
geofence), and how far from the pad the worst of the vehicles that did not land on it ended.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

from companion.campaign.engines import Engine
from companion.campaign.records import TrialRow, read_rows
from companion.campaign.runner import CampaignConfig, CampaignError, run_campaign
from companion.faults import COMBINATIONS, PROFILES, parse_faults
from companion.safety import SafetyConfig

NONE = "none"
MATRIX_MD = "fault_matrix.md"
MATRIX_JSON = "fault_matrix.json"


def matrix_profiles(config: CampaignConfig, chosen: Sequence[str] = ()) -> list[str]:
    """The rows: no faults, then every profile the rig can take and the combinations, or only
    the ``chosen`` profiles (each of which the rig must be able to take)."""
    names = [NONE]
    for name in chosen or [*PROFILES, *COMBINATIONS]:
        try:
            replace(config.rig, faults=",".join(parse_faults(name)))
        except ValueError:
            if chosen:
                raise
            continue  # not injectable on this rig (e.g. wind on an external autopilot)
        names.append(name)
    return names


def run_fault_matrix(out: Path, config: CampaignConfig, *, resume: bool = False,
                     engine: Engine | None = None,
                     on_campaign: Callable[[str], dict] | None = None,
                     profiles: Sequence[str] = ()) -> list[dict]:
    """Run the campaign of ``config`` once per profile into ``out``/PROFILE (all of them, or
    ``profiles``); returns the table's rows (also written to fault_matrix.md/.json).
    ``on_campaign(name)`` gives the keyword arguments (progress callbacks) for that profile's
    run_campaign."""
    rows_to_fly = matrix_profiles(config, profiles)  # a profile the rig cannot take: now
    if not resume and out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out} already exists and is not empty: pass --resume to continue "
                            "the matrix, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in rows_to_fly:
        faults = "" if name == NONE else ",".join(parse_faults(name))
        folder = out / name
        summary = run_campaign(folder, replace(config, rig=replace(config.rig, faults=faults)),
                               resume=resume and folder.exists(), engine=engine,
                               **(on_campaign(name) if on_campaign else {}))
        rows.append(matrix_row(name, summary, read_rows(folder)))
        write_matrix(out, rows)
    return rows


def matrix_row(name: str, summary: dict, trials: list[TrialRow],
               geofence_m: float = SafetyConfig().geofence_radius_m) -> dict:
    err = summary["error"]
    safe = sum(t.ended_on_ground == 1 and t.end_distance_m <= geofence_m for t in trials)
    off_pad = [t.end_distance_m for t in trials
               if not t.succeeded and math.isfinite(t.end_distance_m)]
    return {"profile": name, "trials": summary["trials"], "success": summary["success"],
            "rmse_x_m": err["x"]["rmse"], "rmse_y_m": err["y"]["rmse"],
            "rmse_theta_rad": err["theta"]["rmse"], "mean_time_s": summary["time_s"]["mean"],
            "safe_ends": safe, "worst_off_pad_m": max(off_pad, default=None)}


def write_matrix(out: Path, rows: list[dict]) -> None:
    (out / MATRIX_JSON).write_text(json.dumps(rows, indent=2) + "\n")
    (out / MATRIX_MD).write_text(render_matrix(rows))


def render_matrix(rows: list[dict]) -> str:
    def num(value: float | None, digits: int) -> str:
        return "-" if value is None else f"{value:.{digits}f}"

    lines = ["| profile | success | RMSE x [m] | RMSE y [m] | RMSE heading [rad] | mean time [s] "
             "| safe ends | worst end off the pad [m] |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        lines.append(f"| {r['profile']} | {r['success']}/{r['trials']} | {num(r['rmse_x_m'], 3)} "
                     f"| {num(r['rmse_y_m'], 3)} | {num(r['rmse_theta_rad'], 4)} "
                     f"| {num(r['mean_time_s'], 1)} | {r['safe_ends']}/{r['trials']} "
                     f"| {num(r['worst_off_pad_m'], 2)} |")
    return "\n".join(lines) + "\n"
