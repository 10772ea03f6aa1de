"""Run a campaign: trials in worker processes, each row written the moment its trial ends.

The campaign's settings are kept in ``campaign.json`` so ``--resume`` carries on with the same
seed and rig, and an existing folder is never overwritten silently.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import os
import shutil
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from companion.campaign.records import TrialRow, append_row, read_rows, write_trajectory
from companion.campaign.report import build_report
from companion.campaign.starts import StartPose, draw_start, trial_seed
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

    def __post_init__(self) -> None:
        if self.trials < 1:
            raise ValueError(f"--trials must be at least 1, got {self.trials}")
        if self.workers < 1:
            raise ValueError(f"--workers must be at least 1, got {self.workers}")


@dataclass(frozen=True, slots=True)
class TrialTask:
    trial: int
    seed: int
    start: StartPose
    rig: RigConfig


def plan_trials(config: CampaignConfig) -> list[TrialTask]:
    tasks = []
    for trial in range(config.trials):
        seed = trial_seed(config.seed, trial)
        start = draw_start(np.random.default_rng(seed))
        tasks.append(TrialTask(trial, seed, start, config.rig))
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


_worker_view: ViewSink | None = None  # a pool worker's live-view sink (set by its initializer)


def _init_worker(messages: object) -> None:
    from companion.live.relay import QueueSink

    global _worker_view
    _worker_view = QueueSink(messages)  # type: ignore[arg-type]


def _run_trial_in_worker(task: TrialTask) -> tuple[TrialTask, LandingResult]:
    return run_trial(task, _worker_view)


def _stored_meta(out: Path) -> dict:
    meta_path = out / CAMPAIGN_JSON
    if not meta_path.exists():
        raise CampaignError(f"{out} holds no campaign to resume (no {CAMPAIGN_JSON})")
    return json.loads(meta_path.read_text())


def stored_settings(out: Path) -> dict:
    """The settings a campaign in ``out`` was started with (``trials``, ``seed``, ``rig``)."""
    return _stored_meta(out)["settings"]


def _differences(stored: dict, settings: dict) -> list[str]:
    named = [(key, stored[key], settings[key]) for key in ("trials", "seed")]
    # a setting newer than the stored campaign was at its default there
    defaults = asdict(RigConfig())
    named += [(key, stored["rig"].get(key, defaults[key]), value)
              for key, value in settings["rig"].items()]
    return [f"{key} {old!r} there, {new!r} now" for key, old, new in named if old != new]


def prepare_directory(out: Path, config: CampaignConfig, resume: bool) -> float:
    """Create or check the campaign folder; returns the wall seconds already spent in it."""
    settings = {"trials": config.trials, "seed": config.seed, "rig": asdict(config.rig)}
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


def run_campaign(out: Path, config: CampaignConfig, *, resume: bool = False,
                 on_start: Callable[[list[TrialRow]], None] | None = None,
                 on_trial: Callable[[TrialRow], None] | None = None,
                 view: ViewSink | None = None) -> dict:
    """Run (or resume) the campaign into ``out``; returns the summary. ``on_start(rows)`` gets
    the rows already on disk once the folder is ready, ``on_trial(row)`` each new row once it is
    on disk (the CLI's progress bar); ``view`` the live view's messages of every trial (from
    the workers through a queue)."""
    wall_before = prepare_directory(out, config, resume)
    settings = {"trials": config.trials, "seed": config.seed, "rig": asdict(config.rig)}
    rows = read_rows(out)
    if on_start:
        on_start(rows)
    done = {row.trial for row in rows}
    pending = [t for t in plan_trials(config) if t.trial not in done]
    if config.record:
        pending = [_recorded(out, task) for task in pending]
    started = time.monotonic()

    def record(task: TrialTask, result: LandingResult) -> None:
        write_trajectory(out, task.trial, result.trajectory)
        row = TrialRow.from_result(task.trial, task.seed, task.start, result)
        append_row(out, row)
        _write_meta(out, settings, wall_before + time.monotonic() - started)
        if on_trial:
            on_trial(row)

    try:
        if config.workers == 1 or len(pending) <= 1:
            for task in pending:
                record(*run_trial(task, view))
        else:
            ctx = multiprocessing.get_context("spawn")  # no inherited threads or sockets
            with ExitStack() as stack:
                pool_options = {}
                if view is not None:
                    from companion.live.relay import relayed

                    messages = stack.enter_context(relayed(ctx, view))
                    pool_options = {"initializer": _init_worker, "initargs": (messages,)}
                pool = stack.enter_context(ctx.Pool(min(config.workers, len(pending)),
                                                    **pool_options))
                for task, result in pool.imap_unordered(_run_trial_in_worker, pending):
                    record(task, result)
    finally:
        wall_s = wall_before + time.monotonic() - started
        _write_meta(out, settings, wall_s)
    return build_report(out, wall_s)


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
