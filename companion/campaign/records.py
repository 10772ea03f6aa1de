"""The campaign's files on disk: one CSV row per finished trial, one trajectory file per trial.

Rows are appended and flushed the moment a trial ends, so an interrupted campaign keeps every
finished trial and `--resume` can carry on from them.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path

from companion.campaign.starts import StartPose
from companion.faults import COUNT_NAMES
from companion.result import LandingResult, TrajectorySample

TRIALS_CSV = "trials.csv"
TRAJECTORY_DIR = "trajectories"


@dataclass(frozen=True, slots=True)
class TrialRow:
    trial: int
    seed: int
    start_x_m: float
    start_y_m: float
    start_alt_m: float
    start_yaw_deg: float
    outcome: str
    reason: str
    time_s: float
    error_x_m: float
    error_y_m: float
    error_theta_rad: float
    setpoints: int
    bad_messages: int
    watchdog_trips: int
    sim_s: float
    wall_s: float
    # What the errors follow ("ground_truth" | "estimate"); the true error when the DUT said
    # `l:` (the autopilot's own land adds the rest); the estimate's error at touchdown.
    pose_source: str = ""
    handover_error_x_m: float = math.nan
    handover_error_y_m: float = math.nan
    handover_error_theta_rad: float = math.nan
    estimate_error_x_m: float = math.nan
    estimate_error_y_m: float = math.nan
    estimate_error_theta_rad: float = math.nan
    # The fault profiles injected ("a+b", "" for none) and what they did (FaultCounts).
    faults: str = ""
    serial_bytes_corrupted: int = 0
    serial_bursts: int = 0
    serial_lines_delayed: int = 0
    frames_dropped: int = 0
    frames_delayed: int = 0
    range_outliers: int = 0
    range_invalid: int = 0
    range_dropout_readings: int = 0
    mavlink_packets_lost: int = 0
    mavlink_packets_relayed: int = 0
    dut_resets: int = 0
    companion_crashes: int = 0
    dut_retriggers: int = 0     # T111 sent again after the DUT fell silent
    rig_retries: int = 0        # flown again on a fresh SITL: the rig failed before the trigger
    # How the trial left the vehicle: 1 on the ground and disarmed, 0 not, -1 not known; how
    # far from the pad its last known position was.
    ended_on_ground: int = -1
    end_distance_m: float = math.nan
    fault_drift_m: float = math.nan  # from where a crash fault struck to where it came down,
    fault_to_ground_s: float = math.nan  # and how long the autopilot took to land and disarm

    @property
    def succeeded(self) -> bool:
        return self.outcome == "success"

    @classmethod
    def from_result(cls, trial: int, seed: int, start: StartPose,
                    result: LandingResult) -> "TrialRow":
        nan = math.nan
        return cls(
            trial=trial, seed=seed, start_x_m=start.north_m, start_y_m=start.east_m,
            start_alt_m=start.altitude_m, start_yaw_deg=start.yaw_deg,
            outcome=result.outcome, reason=result.reason or "",
            time_s=nan if result.time_s is None else result.time_s,
            error_x_m=nan if result.error_x_m is None else result.error_x_m,
            error_y_m=nan if result.error_y_m is None else result.error_y_m,
            error_theta_rad=nan if result.error_theta_rad is None else result.error_theta_rad,
            setpoints=result.setpoints, bad_messages=result.bad_messages,
            watchdog_trips=result.watchdog_trips, sim_s=result.sim_s, wall_s=result.wall_s,
            pose_source=result.pose_source or "",
            **_error_columns("handover_error", result.handover_error),
            **_error_columns("estimate_error", result.estimate_error),
            faults=result.faults, **result.fault_counts,
            dut_retriggers=result.dut_retriggers, rig_retries=result.rig_retries,
            ended_on_ground=-1 if result.ended_on_ground is None else int(result.ended_on_ground),
            end_distance_m=nan if result.end_distance_m is None else result.end_distance_m,
            fault_drift_m=nan if result.fault_drift_m is None else result.fault_drift_m,
            fault_to_ground_s=(nan if result.fault_to_ground_s is None
                               else result.fault_to_ground_s),
        )

    @property
    def fault_counts(self) -> dict[str, int]:
        return {name: getattr(self, name) for name in COUNT_NAMES}


def _error_columns(prefix: str, error: tuple[float, float, float] | None) -> dict[str, float]:
    x, y, theta = (math.nan,) * 3 if error is None else error
    return {f"{prefix}_x_m": x, f"{prefix}_y_m": y, f"{prefix}_theta_rad": theta}


COLUMNS = [f.name for f in fields(TrialRow)]
_TYPES = {f.name: f.type for f in fields(TrialRow)}
_DEFAULTED = {f.name for f in fields(TrialRow) if f.default is not MISSING}


def _float_or_nan(text: str) -> float:
    return math.nan if text == "" else float(text)


_CASTS = {"int": int, "float": _float_or_nan, "str": str}


class CampaignFileError(ValueError):
    """trials.csv is not a campaign's file (wrong header or an unreadable row)."""


def append_row(directory: Path, row: TrialRow) -> None:
    path = directory / TRIALS_CSV
    _drop_torn_line(path)
    _upgrade_columns(directory)
    new_file = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        if new_file:
            writer.writeheader()
        writer.writerow({k: _format(v) for k, v in asdict(row).items()})
        handle.flush()
        os.fsync(handle.fileno())


def _drop_torn_line(path: Path) -> None:
    """Cut a last line that an interruption left unfinished (no line end), so the next row
    starts on a line of its own instead of being glued onto the fragment."""
    if not path.exists():
        return
    with path.open("rb+") as handle:
        data = handle.read()
        if data and not data.endswith(b"\n"):
            handle.truncate(data.rfind(b"\n") + 1)


def _upgrade_columns(directory: Path) -> None:
    """A trials.csv written before columns were added: rewrite it with today's columns (the
    new ones at their defaults), so rows appended now line up with its header."""
    path = directory / TRIALS_CSV
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open(newline="") as handle:
        header = next(csv.reader(handle), None)
    if header == COLUMNS:
        return
    rows = read_rows(directory)
    tmp = directory / (TRIALS_CSV + ".tmp")
    with tmp.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _format(v) for k, v in asdict(row).items()})
        handle.flush()
        os.fsync(handle.fileno())
    tmp.replace(path)


def _known_columns(fieldnames: list[str] | None) -> bool:
    """The campaign's columns, or those of an earlier version: the same in the same order, with
    only columns that have defaults missing."""
    if not fieldnames:
        return False
    missing = [name for name in COLUMNS if name not in fieldnames]
    return ([name for name in COLUMNS if name in fieldnames] == fieldnames
            and all(name in _DEFAULTED for name in missing))


def read_rows(directory: Path) -> list[TrialRow]:
    """Every complete row of trials.csv, sorted by trial id. A last line without its line end
    was cut by an interruption and is not a row, even where its fields look whole (a number
    cut short still parses)."""
    path = directory / TRIALS_CSV
    if not path.exists():
        return []
    with path.open(newline="") as handle:
        text = handle.read()
    if not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
    rows: dict[int, TrialRow] = {}
    reader = csv.DictReader(io.StringIO(text, newline=""))
    if text and not _known_columns(reader.fieldnames):
        raise CampaignFileError(f"{path} does not have the campaign's columns")
    for line in reader:
        if None in line.values() or None in line:
            raise CampaignFileError(f"{path}: row with a wrong number of fields: {line}")
        try:
            row = TrialRow(**{k: _CASTS[_TYPES[k]](v) for k, v in line.items()})
        except ValueError as exc:
            raise CampaignFileError(f"{path}: unreadable row {line}: {exc}") from None
        rows[row.trial] = row
    return [rows[k] for k in sorted(rows)]


def write_trajectory(directory: Path, trial: int, samples: list[TrajectorySample]) -> None:
    folder = directory / TRAJECTORY_DIR
    folder.mkdir(exist_ok=True)
    tmp = folder / f".trial_{trial:04d}.csv.tmp"
    with tmp.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["t_s", "north_m", "east_m", "altitude_m", "yaw_rad"])
        for s in samples:
            writer.writerow([f"{s.t_s:.3f}", f"{s.north_m:.4f}", f"{s.east_m:.4f}",
                             f"{s.altitude_m:.4f}", f"{s.yaw_rad:.4f}"])
    tmp.replace(folder / f"trial_{trial:04d}.csv")


def read_trajectory(directory: Path, trial: int) -> list[TrajectorySample]:
    path = directory / TRAJECTORY_DIR / f"trial_{trial:04d}.csv"
    if not path.exists():
        return []
    with path.open(newline="") as handle:
        reader = csv.reader(handle)
        next(reader, None)
        return [TrajectorySample(*(float(v) for v in line)) for line in reader if len(line) == 5]


def _format(value: object) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)
