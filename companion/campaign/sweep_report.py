"""A sweep's tables and figures, from its cells' campaign folders.

- ``trials.csv`` and ``trials.parquet``: every trial of every cell, one row each, with the
  cell and its parameter values as the first columns (then a campaign's trials.csv columns);
- ``cells.csv``: one row per cell: its values, success, RMSE x / y / heading, mean time,
  failures by reason;
- ``summary.json``: the spec's seed, trials per cell, parameters, and the cells' rows;
- ``sweep.png``: for one varied parameter, each metric against it with 95 % intervals; for
  two, a heatmap per metric; for more, each metric against each parameter (the other
  parameters pooled).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np

from companion.campaign.records import COLUMNS, TrialRow, read_rows
from companion.campaign.summary import failure_reasons
from companion.campaign.sweep import SweepSpec

TRIALS_CSV = "trials.csv"
TRIALS_PARQUET = "trials.parquet"
CELLS_CSV = "cells.csv"
SUMMARY_JSON = "summary.json"
SWEEP_PNG = "sweep.png"
METRICS = (("success_rate", "success rate"), ("rmse_x_m", "RMSE x [m]"),
           ("rmse_y_m", "RMSE y [m]"), ("mean_time_s", "mean time [s]"))
_BOOTSTRAP = 1000


def build_sweep_report(out: Path, spec: SweepSpec, folders: Sequence[Path],
                       summaries: Sequence[dict], wall_s: float) -> dict:
    rows_by_cell = [read_rows(folder) for folder in folders]
    table = trial_table(spec, rows_by_cell)
    _write_csv(out / TRIALS_CSV, table, ["cell", *spec.parameters, *COLUMNS])
    _write_parquet(out / TRIALS_PARQUET, table)
    cells = [cell_row(spec, i, rows, summaries[i]) for i, rows in enumerate(rows_by_cell)]
    _write_csv(out / CELLS_CSV, cells, list(cells[0]) if cells else ["cell"])
    summary = {
        "seed": spec.seed, "trials_per_cell": spec.trials, "parameters": list(spec.parameters),
        "fixed": dict(spec.fixed), "cells": cells,
        "trials": sum(len(rows) for rows in rows_by_cell),
        "success": sum(r.succeeded for rows in rows_by_cell for r in rows),
        "wall_s": wall_s,
    }
    tmp = out / (SUMMARY_JSON + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(out / SUMMARY_JSON)
    if spec.parameters and table:
        plot_sweep(spec, rows_by_cell, out / SWEEP_PNG)
    return summary


def trial_table(spec: SweepSpec, rows_by_cell: Sequence[Sequence[TrialRow]]) -> list[dict]:
    return [{"cell": cell.index, **dict(cell.values), **asdict(row)}
            for cell, rows in zip(spec.cells, rows_by_cell) for row in rows]


def cell_row(spec: SweepSpec, index: int, rows: Sequence[TrialRow], summary: dict) -> dict:
    err = summary["error"]
    reasons = failure_reasons(rows)
    return {"cell": index, **dict(spec.cells[index].values), "trials": summary["trials"],
            "success": summary["success"],
            "success_rate": summary["success"] / summary["trials"] if summary["trials"] else None,
            "rmse_x_m": err["x"]["rmse"], "rmse_y_m": err["y"]["rmse"],
            "rmse_theta_rad": err["theta"]["rmse"], "mean_time_s": summary["time_s"]["mean"],
            "failures": "; ".join(f"{k} {v}" for k, v in sorted(reasons.items()))}


def _write_csv(path: Path, rows: Sequence[dict], columns: Sequence[str]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _format(v) for k, v in row.items()})
    tmp.replace(path)


def _write_parquet(path: Path, rows: Sequence[dict]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not rows:
        return
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(pa.Table.from_pylist(list(rows)), tmp)
    tmp.replace(path)


def _format(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.6g}"
    return str(value)


# ---- intervals ---------------------------------------------------------------------------

def metric_with_interval(name: str, rows: Sequence[TrialRow],
                         rng: np.random.Generator) -> tuple[float, float, float]:
    """``name`` of METRICS over ``rows`` and its 95 % interval: Wilson's for the success
    rate, Student's t for the mean time, a bootstrap for an RMSE. NaN where there is none."""
    nan = (math.nan,) * 3
    if name == "success_rate":
        n = len(rows)
        return wilson(sum(r.succeeded for r in rows), n) if n else nan
    ok = [r for r in rows if r.succeeded]
    if name == "mean_time_s":
        t = np.array([r.time_s for r in ok])
        if len(t) == 0:
            return nan
        half = 1.96 * float(np.std(t, ddof=1)) / math.sqrt(len(t)) if len(t) > 1 else 0.0
        return float(np.mean(t)), float(np.mean(t)) - half, float(np.mean(t)) + half
    errors = np.array([getattr(r, "error_x_m" if name == "rmse_x_m" else "error_y_m")
                       for r in ok])
    if len(errors) == 0:
        return nan
    rmse = float(np.sqrt(np.mean(errors ** 2)))
    picks = rng.integers(len(errors), size=(_BOOTSTRAP, len(errors)))
    boot = np.sqrt(np.mean(errors[picks] ** 2, axis=1))
    return rmse, float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float, float]:
    """The success rate and Wilson's score interval (sound at 0 % and 100 %, unlike p +/- z*se)."""
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return p, max(0.0, centre - half), min(1.0, centre + half)


# ---- figures -------------------------------------------------------------------------------

def plot_sweep(spec: SweepSpec, rows_by_cell: Sequence[Sequence[TrialRow]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(0)
    if len(spec.parameters) == 2:
        fig = _heatmaps(plt, spec, rows_by_cell, rng)
    else:
        fig = _lines(plt, spec, rows_by_cell, rng)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def _lines(plt, spec, rows_by_cell, rng):
    """Each metric against each parameter, pooling the cells that share its value."""
    params = spec.parameters
    fig, axes = plt.subplots(len(params), len(METRICS), squeeze=False,
                             figsize=(3.6 * len(METRICS), 3.0 * len(params)))
    for p_index, key in enumerate(params):
        values = _distinct(cell.values[p_index][1] for cell in spec.cells)
        pooled = [[r for cell, rows in zip(spec.cells, rows_by_cell)
                   if cell.values[p_index][1] == v for r in rows] for v in values]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        x = np.array(values, dtype=float) if numeric else np.arange(len(values))
        for m_index, (metric, label) in enumerate(METRICS):
            ax = axes[p_index][m_index]
            stats = np.array([metric_with_interval(metric, rows, rng) for rows in pooled])
            ax.errorbar(x, stats[:, 0], yerr=[stats[:, 0] - stats[:, 1], stats[:, 2] - stats[:, 0]],
                        marker="o", capsize=3)
            if not numeric:
                ax.set_xticks(x, [str(v) or "(none)" for v in values], rotation=20)
            ax.set_xlabel(key)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
    fig.suptitle("sweep: each metric with its 95 % interval")
    return fig


def _heatmaps(plt, spec, rows_by_cell, rng):
    (key_a, key_b) = spec.parameters
    values_a = _distinct(cell.values[0][1] for cell in spec.cells)
    values_b = _distinct(cell.values[1][1] for cell in spec.cells)
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS), 3.8), squeeze=False)
    for m_index, (metric, label) in enumerate(METRICS):
        grid = np.full((len(values_a), len(values_b)), np.nan)
        for cell, rows in zip(spec.cells, rows_by_cell):
            i, j = values_a.index(cell.values[0][1]), values_b.index(cell.values[1][1])
            grid[i, j] = metric_with_interval(metric, rows, rng)[0]
        ax = axes[0][m_index]
        limits = {"vmin": 0.0, "vmax": 1.0} if metric == "success_rate" else {}
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", **limits)
        for i in range(len(values_a)):
            for j in range(len(values_b)):
                if math.isfinite(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center", color="w",
                            fontsize=8)
        ax.set_xticks(range(len(values_b)), [_tick(v) for v in values_b])
        ax.set_yticks(range(len(values_a)), [_tick(v) for v in values_a])
        ax.set_xlabel(key_b)
        ax.set_ylabel(key_a)
        ax.set_title(label)
        fig.colorbar(image, ax=ax)
    return fig


def _distinct(values) -> list:
    seen: list = []
    for v in values:
        if v not in seen:
            seen.append(v)
    return seen


def _tick(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value) or "(none)"
