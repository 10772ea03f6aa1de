"""Run a campaign: trials in worker processes, each row written the moment its trial ends.

The campaign's settings are kept in ``campaign.json`` so ``--resume`` carries on with the same
seed and rig, and an existing folder is never overwritten silently.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from companion.campaign.engines import Engine, LocalEngine
from companion.campaign.records import TrialRow, append_row, read_rows, write_trajectory
from companion.campaign.report import build_report
from companion.campaign.starts import (ALTITUDE_LIMITS_M, ALTITUDE_RANGE_M, StartPose,
                                       draw_start, trial_seed)
from companion.result import FAILURE, LandingResult
from companion.rig import RigConfig
from protocol.errors import HilLandingError

if TYPE_CHECKING:
    from companion.live import ViewSink

log = logging.getLogger(__name__)

CAMPAIGN_JSON = "campaign.json"
RECORDINGS_DIR = "recordings"


class CampaignError(HilLandingError):
    """The campaign cannot start or resume (folder in use, settings differ, ...)."""


@dataclass(frozen=True, slots=True)
class CampaignConfig:
    trials: int = 100
    seed: int = 0
    workers: int = field(default_factory=lambda: os.cpu_count() or 1)
    rig: RigConfig = field(default_factory=RigConfig)
    record: bool = False  # each trial into recordings/trial_NNNN (no PNG frames)
    altitude_range_m: tuple[float, float] = ALTITUDE_RANGE_M  # of the start distribution

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"--trials must be at least 1, got {self.trials}")
        if self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {self.workers}")
        low, high = self.altitude_range_m
        if not ALTITUDE_LIMITS_M[0] <= low <= high <= ALTITUDE_LIMITS_M[1]:
            raise ValueError(f"start altitudes must lie within {ALTITUDE_LIMITS_M[0]:g}.."
                             f"{ALTITUDE_LIMITS_M[1]:g} m, lowest first, got {low:g}..{high:g}")

    def settings(self) -> dict:
        """What campaign.json keeps of it (as JSON would give it back, for comparing)."""
        return json.loads(json.dumps({"trials": self.trials, "seed": self.seed,
                                      "rig": asdict(self.rig),
                                      "altitude_range_m": self.altitude_range_m}))


@dataclass(frozen=True, slots=True)
class TrialTask:
    trial: int
    seed: int
    start: StartPose
    rig: RigConfig
    cell: int = 0  # which of a sweep's cells (campaign folders) it belongs to


def plan_trials(config: CampaignConfig, cell: int = 0) -> list[TrialTask]:
    tasks = []
    for trial in range(config.trials):
        seed = trial_seed(config.seed, trial)
        start = draw_start(np.random.default_rng(seed), config.altitude_range_m)
        tasks.append(TrialTask(trial, seed, start, config.rig, cell))
    return tasks


def run_trial(task: TrialTask, view: ViewSink | None = None) -> tuple[TrialTask, LandingResult]:
    """One trial in a fresh rig; any failure of the rig is a failed trial, not a dead campaign.
    ``view``: where the live view's messages go."""
    from companion.session import fly_trial  # heavy imports stay in the workers

    started = time.monotonic()
    try:
        result = fly_trial(task.rig, task.start, seed=task.seed, view=view,
                           label=str(task.trial))
    except HilLandingError as exc:
        result = LandingResult(outcome=FAILURE, reason=f"error: {exc}")
    result.wall_s = time.monotonic() - started
    return task, result


def _stored_meta(out: Path) -> dict:
    meta_path = out / CAMPAIGN_JSON
    if not meta_path.exists():
        raise CampaignError(f"{out} holds no campaign to resume (no {CAMPAIGN_JSON})")
    return json.loads(meta_path.read_text())


def stored_settings(out: Path) -> dict:
    """The settings a campaign in ``out`` was started with (``trials``, ``seed``, ``rig``)."""
    return _stored_meta(out)["settings"]


def _differences(stored: dict, settings: dict) -> list[str]:
    # a setting newer than the stored campaign was at its default there
    named = [(key, stored.get(key, list(ALTITUDE_RANGE_M)), settings[key])
             for key in ("trials", "seed", "altitude_range_m")]
    defaults = json.loads(json.dumps(asdict(RigConfig())))
    named += [(key, stored["rig"].get(key, defaults[key]), value)
              for key, value in settings["rig"].items()]
    return [f"{key} {old!r} there, {new!r} now" for key, old, new in named if old != new]


def prepare_directory(out: Path, config: CampaignConfig, resume: bool) -> float:
    """Create or check the campaign folder; returns the wall seconds already spent in it."""
    settings = config.settings()
    if resume:
        meta = _stored_meta(out)
        differences = _differences(meta["settings"], settings)
        if differences:
            raise CampaignError(f"{out} was started with other settings ({'; '.join(differences)})"
                                ": repeat its options, or choose another --out")
        return float(meta.get("wall_s", 0.0))
    if out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out} already exists and is not empty: pass --resume to continue it, "
                            "or choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        _write_meta(out, settings, 0.0)
    except OSError as exc:
        raise CampaignError(f"cannot write to {out}: {exc.strerror or exc}") from None
    return 0.0


@dataclass(frozen=True, slots=True)
class CampaignCell:
    """One campaign folder of a run: a campaign is one of them, a sweep one per cell."""

    folder: Path
    config: CampaignConfig
    resume: bool = False  # carry on with what the folder holds (it must hold a campaign)
    title: str = "Landing campaign"


def run_campaign(out: Path, config: CampaignConfig, *, resume: bool = False,
                 on_start: Callable[[list[TrialRow]], None] | None = None,
                 on_trial: Callable[[TrialRow], None] | None = None,
                 view: ViewSink | None = None, engine: Engine | None = None) -> dict:
    """Run (or resume) the campaign into ``out``; returns the summary. ``on_start(rows)`` gets
    the rows already on disk once the folder is ready, ``on_trial(row)`` each new row once it is
    on disk (the CLI's progress bar); ``view`` the live view's messages of every trial (from
    the workers through a queue); ``engine`` where the trials run (default: this machine's
    ``config.workers`` processes)."""
    return run_cells([CampaignCell(out, config, resume)], on_start=on_start, on_trial=on_trial,
                     engine=engine or LocalEngine(config.workers, view))[0]


def run_cells(cells: Sequence[CampaignCell], engine: Engine, *,
              on_start: Callable[[list[TrialRow]], None] | None = None,
              on_trial: Callable[[TrialRow], None] | None = None) -> list[dict]:
    """Run (or resume) every cell's campaign, their trials together on ``engine``, each row
    into its cell's folder the moment its trial ends; returns each cell's summary."""
    walls_before = [prepare_directory(c.folder, c.config, c.resume) for c in cells]
    settings = [c.config.settings() for c in cells]
    on_disk = [read_rows(c.folder) for c in cells]
    if on_start:
        on_start([row for rows in on_disk for row in rows])
    pending = []
    for index, (cell, rows) in enumerate(zip(cells, on_disk)):
        done = {row.trial for row in rows}
        tasks = [t for t in plan_trials(cell.config, index) if t.trial not in done]
        if cell.config.record:
            tasks = [_recorded(cell.folder, task) for task in tasks]
        pending += tasks
    started = time.monotonic()

    def wall_s(index: int) -> float:
        return walls_before[index] + time.monotonic() - started

    try:
        for task, result in engine.run(pending):
            folder = cells[task.cell].folder
            write_trajectory(folder, task.trial, result.trajectory)
            row = TrialRow.from_result(task.trial, task.seed, task.start, result)
            append_row(folder, row)
            _write_meta(folder, settings[task.cell], wall_s(task.cell))
            if on_trial:
                on_trial(row)
    finally:
        for index, cell in enumerate(cells):
            _write_meta(cell.folder, settings[index], wall_s(index))
    return [build_report(c.folder, wall_s(i), c.title) for i, c in enumerate(cells)]


def _recorded(out: Path, task: TrialTask) -> TrialTask:
    """The task recording into its folder; what an interrupted run left there goes (the trial
    is flown again)."""
    folder = out / RECORDINGS_DIR / f"trial_{task.trial:04d}"
    if folder.exists():
        shutil.rmtree(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    return replace(task, rig=replace(task.rig, record=str(folder), record_frames=False))


def _write_meta(out: Path, settings: dict, wall_s: float) -> None:
    tmp = out / (CAMPAIGN_JSON + ".tmp")
    tmp.write_text(json.dumps({"settings": settings, "wall_s": wall_s}, indent=2) + "\n")
    tmp.replace(out / CAMPAIGN_JSON)


def campaign_wall_s(out: Path) -> float:
    meta_path = out / CAMPAIGN_JSON
    if meta_path.exists():
        return float(json.loads(meta_path.read_text()).get("wall_s", 0.0))
    return float(sum(r.wall_s for r in read_rows(out)))
