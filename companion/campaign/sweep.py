"""`hil-landing sweep SPEC.toml`: a parameter study, one campaign per cell.

A spec names the settings to vary and their values (docs/sweeps.md)::

    seed = 1
    trials = 3            # per cell
    [fixed]               # the same in every cell (optional)
    "rig.autopilot" = "ardupilot"
    [grid]                # every combination ...
    "controller.k1_xy" = [1.2, 1.8]
    "controller.dwell_s" = [0.5, 1.0]
    # [random]            # ... or this many random draws
    # samples = 8
    # "controller.k1_xy" = {low = 0.8, high = 1.6}   # uniform
    # "rig.faults" = ["", "frame-drops"]             # one of these

Keys: ``controller.FIELD`` (the twin's ControllerConfig), ``rig.FIELD`` (RIG_KEYS: frame rate,
drift, estimator, clean world, wind, fault profiles, personality) and ``start.altitude_min_m`` /
``start.altitude_max_m`` (the start distribution's altitudes). Every cell is an ordinary
campaign folder (``cells/cell_NNN``: trials.csv, report, ``--resume``); all trials of all
cells run together on one engine. A cell's seed derives from the sweep's seed and the cell's
values (not its position), each trial's from the cell's seed and the trial id, so a row never
depends on the workers, the engine or what else the sweep holds. A campaign is the sweep of
one cell without values: its seed is the campaign's own.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import tomllib
import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from companion.campaign.engines import Engine
from companion.campaign.records import TrialRow
from companion.campaign.runner import CampaignCell, CampaignConfig, CampaignError, run_cells
from companion.rig import RigConfig

SWEEP_JSON = "sweep.json"
CELLS_DIR = "cells"
MAX_CELLS = 10_000

_NUMBER = (int, float)
# The rig's settings a sweep may vary: name -> the types its value may have.
RIG_KEYS: dict[str, tuple[type, ...]] = {
    "frame_rate_hz": _NUMBER, "drift_m_s": _NUMBER, "wind_m_s": _NUMBER, "clean": (bool,),
    "estimator": (str,), "faults": (str,), "autopilot": (str,),
}
START_KEYS = ("altitude_min_m", "altitude_max_m")


class SweepSpecError(ValueError):
    """The spec cannot be run: the message names the key (one line)."""


@dataclass(frozen=True, slots=True)
class Cell:
    index: int
    values: tuple[tuple[str, object], ...]  # (key, value) of every varied key, in spec order

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={_show(v)}" for k, v in self.values) or "(no parameters)"


@dataclass(frozen=True, slots=True)
class SweepSpec:
    seed: int
    trials: int
    parameters: tuple[str, ...]              # the varied keys, in spec order
    fixed: tuple[tuple[str, object], ...]    # the same in every cell
    cells: tuple[Cell, ...]
    text: str = ""                           # the spec as given (kept in sweep.json)


def load_spec(path: Path) -> SweepSpec:
    """Read and check a spec file; SweepSpecError (one line) for anything wrong in it."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise SweepSpecError(f"cannot read {path}: {exc.strerror or exc}") from None
    return parse_spec(text)


def parse_spec(text: str) -> SweepSpec:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepSpecError(f"not valid TOML: {exc}") from None
    unknown = set(data) - {"seed", "trials", "fixed", "grid", "random"}
    if unknown:
        raise SweepSpecError(f"unknown top-level key {min(unknown)!r} (known: seed, trials, "
                             "fixed, grid, random)")
    seed = _whole(data.get("seed", 0), "seed", minimum=0)
    trials = _whole(data.get("trials", 1), "trials", minimum=1)
    if "grid" in data and "random" in data:
        raise SweepSpecError("a spec has either [grid] or [random], not both")
    fixed = tuple((key, check_value(key, value))
                  for key, value in _table(data, "fixed").items())
    if "random" in data:
        parameters, rows = _random_cells(_table(data, "random"), seed)
    else:
        parameters, rows = _grid_cells(_table(data, "grid"))
    both = set(parameters) & {k for k, _ in fixed}
    if both:
        raise SweepSpecError(f"{min(both)!r} is both fixed and varied")
    cells = tuple(Cell(i, tuple(zip(parameters, row))) for i, row in enumerate(rows))
    if len(cells) > MAX_CELLS:
        raise SweepSpecError(f"{len(cells)} cells is more than {MAX_CELLS}: split the sweep")
    spec = SweepSpec(seed, trials, parameters, fixed, cells, text)
    for cell in cells:  # every combination must make a rig, before any trial flies
        cell_config(spec, cell, CampaignConfig(workers=1))
    return spec


def check_value(key: str, value: object) -> object:
    """``value`` for ``key``, checked and in its canonical type (a whole number given for a
    float setting becomes a float); SweepSpecError naming the key otherwise."""
    prefix, _, name = key.partition(".")
    if prefix == "controller":
        from zynq.controller import controller_config

        try:
            return getattr(controller_config({name: value}), name)
        except ValueError as exc:
            raise SweepSpecError(f"{key!r}: {exc}") from None
    if prefix == "rig" and name in RIG_KEYS:
        kinds = RIG_KEYS[name]
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            wanted = "a number" if kinds is _NUMBER else f"a {kinds[0].__name__}"
            raise SweepSpecError(f"{key!r} must be {wanted}, got {value!r}")
        return float(value) if kinds is _NUMBER else value
    if prefix == "start" and name in START_KEYS:
        if not isinstance(value, _NUMBER) or isinstance(value, bool):
            raise SweepSpecError(f"{key!r} must be a number, got {value!r}")
        return float(value)
    known = (["controller.FIELD (docs/controller.md)"] + [f"rig.{k}" for k in RIG_KEYS]
             + [f"start.{k}" for k in START_KEYS])
    raise SweepSpecError(f"unknown key {key!r} (known: {', '.join(known)})")


def cell_config(spec: SweepSpec, cell: Cell, base: CampaignConfig) -> CampaignConfig:
    """The campaign of ``cell``: ``base`` with the spec's fixed values and the cell's."""
    controller: dict[str, object] = dict(base.rig.controller)
    rig: dict[str, object] = {}
    low, high = base.altitude_range_m
    for key, value in (*spec.fixed, *cell.values):
        prefix, _, name = key.partition(".")
        if prefix == "controller":
            controller[name] = value
        elif prefix == "rig":
            rig[name] = value
        elif name == "altitude_min_m":
            low = value
        else:
            high = value
    try:
        rig_config = replace(base.rig, **rig, controller=tuple(sorted(controller.items())))
        return replace(base, trials=spec.trials, seed=cell_seed(spec.seed, cell),
                       rig=rig_config, altitude_range_m=(low, high))
    except ValueError as exc:
        raise SweepSpecError(f"cell {cell.label}: {exc}") from None


def cell_seed(sweep_seed: int, cell: Cell) -> int:
    """The seed of a cell's campaign: the sweep's own for a cell without values (a campaign),
    else derived from the sweep's seed and the cell's values."""
    if not cell.values:
        return sweep_seed
    digest = zlib.crc32(json.dumps(cell.values, sort_keys=True).encode())
    return int(np.random.SeedSequence([sweep_seed, digest]).generate_state(1)[0])


def run_sweep(out: Path, spec: SweepSpec, base: CampaignConfig, engine: Engine, *,
              resume: bool = False,
              on_start: Callable[[list[TrialRow]], None] | None = None,
              on_trial: Callable[[TrialRow], None] | None = None) -> dict:
    """Run (or resume) the sweep into ``out``; returns its summary (sweep_report.py)."""
    from companion.campaign.sweep_report import build_sweep_report

    meta = {"spec": spec.text, "rig": json.loads(json.dumps(_rig_fields(base.rig)))}
    meta_path = out / SWEEP_JSON
    wall_before = 0.0
    if resume:
        if not meta_path.exists():
            raise CampaignError(f"{out} holds no sweep to resume (no {SWEEP_JSON})")
        stored = json.loads(meta_path.read_text())
        if {k: stored.get(k) for k in meta} != meta:
            raise CampaignError(f"{out} was started with another spec or rig: repeat them, or "
                                "choose another --out")
        wall_before = float(stored.get("wall_s", 0.0))
    elif out.exists() and any(out.iterdir()):
        raise CampaignError(f"{out} already exists and is not empty: pass --resume to continue "
                            "it, or choose another --out")
    else:
        out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()

    def write_meta() -> float:
        wall_s = wall_before + time.monotonic() - started
        tmp = out / (SWEEP_JSON + ".tmp")
        tmp.write_text(json.dumps({**meta, "wall_s": wall_s}, indent=2) + "\n")
        tmp.replace(meta_path)
        return wall_s

    write_meta()
    cells = []
    for cell in spec.cells:
        folder = out / CELLS_DIR / f"cell_{cell.index:03d}"
        cells.append(CampaignCell(folder, cell_config(spec, cell, base),
                                  resume=resume and folder.exists(),
                                  title=f"Sweep cell {cell.index}: {cell.label}"))
    try:
        summaries = run_cells(cells, engine, on_start=on_start, on_trial=on_trial)
    finally:
        wall_s = write_meta()
    return build_sweep_report(out, spec, [c.folder for c in cells], summaries, wall_s)


def _rig_fields(rig: RigConfig) -> dict:
    return {f.name: getattr(rig, f.name) for f in fields(rig)}


def _grid_cells(table: Mapping[str, object]) -> tuple[tuple[str, ...], list[tuple]]:
    keys, choices = [], []
    for key, values in table.items():
        if not isinstance(values, list) or not values:
            raise SweepSpecError(f"[grid] {key!r} must be a list of values, got {values!r}")
        keys.append(key)
        choices.append([check_value(key, v) for v in values])
    return tuple(keys), list(itertools.product(*choices))


def _random_cells(table: Mapping[str, object], seed: int) -> tuple[tuple[str, ...], list[tuple]]:
    table = dict(table)
    samples = _whole(table.pop("samples", None), "[random] samples", minimum=1)
    draws: list[tuple[str, Callable[[np.random.Generator], object]]] = []
    for key, what in table.items():
        if isinstance(what, dict) and set(what) == {"low", "high"}:
            low, high = (check_value(key, what[k]) for k in ("low", "high"))
            if not (isinstance(low, float) and isinstance(high, float) and low <= high):
                raise SweepSpecError(f"[random] {key!r}: low and high must be numbers, low first")
            draws.append((key, lambda rng, lo=low, hi=high: float(rng.uniform(lo, hi))))
        elif isinstance(what, list) and what:
            options = [check_value(key, v) for v in what]
            draws.append((key, lambda rng, opts=options: opts[int(rng.integers(len(opts)))]))
        else:
            raise SweepSpecError(f"[random] {key!r} must be {{low = A, high = B}} or a list of "
                                 f"values, got {what!r}")
    rng = np.random.default_rng([seed, 0x5EE9])
    rows = [tuple(check_value(key, draw(rng)) for key, draw in draws) for _ in range(samples)]
    return tuple(key for key, _ in draws), rows


def _table(data: dict, name: str) -> dict:
    table = data.get(name, {})
    if not isinstance(table, dict):
        raise SweepSpecError(f"[{name}] must be a table of \"key\" = value lines")
    return table


def _whole(value: object, name: str, minimum: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise SweepSpecError(f"{name} must be a whole number >= {minimum}, got {value!r}")
    return value


def _show(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    return repr(value) if isinstance(value, str) else str(value)

