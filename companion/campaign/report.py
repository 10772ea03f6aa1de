"""`report.md`: the paper's three tables beside ours, with the plots embedded."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from companion.campaign import plots
from companion.campaign.records import TrialRow, read_rows, read_trajectory
from companion.campaign.summary import failure_reasons, summarize

SUMMARY_JSON = "summary.json"
REPORT_MD = "report.md"

# The paper's figures over 100 trials (Tables I-III). Its "MSE" column is compared with ours.
PAPER = {
    "success": 100, "failure": 0, "trials": 100,
    "mse": {"x": 0.3375, "y": 0.8672, "theta": 0.7505},
    "time_s": {"mean": 43.02, "median": 43.83, "max": 59.38, "min": 25.89},
}


def write_summary(directory: Path, rows: Sequence[TrialRow], wall_s: float) -> dict:
    summary = summarize(rows, wall_s)
    tmp = directory / (SUMMARY_JSON + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n")
    tmp.replace(directory / SUMMARY_JSON)
    return summary


def build_report(directory: Path, wall_s: float, title: str = "Landing campaign") -> dict:
    """Rebuild summary.json, the plots and report.md from trials.csv (and the trajectories)."""
    rows = read_rows(directory)
    summary = write_summary(directory, rows, wall_s)
    plots.plot_starts(rows, directory / plots.STARTS_PNG)
    trajectories = {r.trial: read_trajectory(directory, r.trial) for r in rows}
    plots.plot_trajectories(trajectories, directory / plots.TRAJECTORIES_PNG)
    plots.plot_errors(rows, directory / plots.ERRORS_PNG)
    (directory / REPORT_MD).write_text(render_markdown(summary, rows, title))
    return summary


def render_markdown(summary: dict, rows: Sequence[TrialRow], title: str) -> str:
    n = summary["trials"] or 1
    err, t = summary["error"], summary["time_s"]
    lines = [f"# {title}", ""]
    sim, wall = summary["sim_s"], summary["wall_s"]
    if wall:
        lines += [f"{summary['trials']} trials, {sim:.0f} s simulated in {wall:.0f} s wall "
                  f"(real-time factor {sim / wall:.1f}x).", ""]
    lines += [
        "## Landing procedure completion", "",
        "| ending | this run | % | paper | % |", "| --- | ---: | ---: | ---: | ---: |",
        f"| success | {summary['success']} | {100 * summary['success'] / n:.0f} | {PAPER['success']} | 100 |",
        f"| failure | {summary['failure']} | {100 * summary['failure'] / n:.0f} | {PAPER['failure']} | 0 |",
    ]
    reasons = failure_reasons(rows)
    if reasons:
        lines += ["", "Failures by reason: " + ", ".join(f"{k} {v}" for k, v in sorted(reasons.items()))]
    lines += [
        "", "## Landing accuracy (successful trials)", "",
        "The paper reports a \"mean square error\"; we give MSE, RMSE and mean absolute error.",
        "", "| | MSE | RMSE | mean abs | paper MSE |", "| --- | ---: | ---: | ---: | ---: |",
    ]
    for key, unit in (("x", "m"), ("y", "m"), ("theta", "rad")):
        e = err[key]
        lines.append(f"| {key} [{unit}] | {_sci(e['mse'])} | {_num(e['rmse'])} | "
                     f"{_num(e['mean_abs'])} | {PAPER['mse'][key]} |")
    handover = summary.get("error_at_handover", {})
    if handover and handover["x"]["rmse"] is not None:
        lines += ["", "At the hand-over (`l:`), before the autopilot's own land: RMSE "
                  f"x {_num(handover['x']['rmse'])} m, y {_num(handover['y']['rmse'])} m, "
                  f"theta {_num(handover['theta']['rmse'])} rad."]
    if summary.get("pose_source"):
        lines += ["", "Errors measured on: " + ", ".join(summary["pose_source"])
                  + " (`ground_truth`: the simulator's true pose; `estimate`: the autopilot's)."]
    lines += [
        "", "## Landing time, trigger to touchdown [s]", "",
        "| | mean | median | max | min |", "| --- | ---: | ---: | ---: | ---: |",
        f"| this run | {_num(t['mean'], 2)} | {_num(t['median'], 2)} | {_num(t['max'], 2)} | {_num(t['min'], 2)} |",
        "| paper | 43.02 | 43.83 | 59.38 | 25.89 |",
        *_fault_sections(summary.get("faults")),
        "", "## Figures", "",
        f"![start points]({plots.STARTS_PNG})", "",
        f"![trajectories]({plots.TRAJECTORIES_PNG})", "",
        f"![final errors]({plots.ERRORS_PNG})", "",
    ]
    return "\n".join(lines)


def _fault_sections(faults: dict | None) -> list[str]:
    """One section per injected fault profile: what it does, and what it did in this run."""
    if not faults or not faults["profiles"]:
        return []
    from companion.faults import PROFILES

    lines = ["", "## Faults injected", "",
             "What every trial was put through (docs/faults.md), and what the faults did over "
             "the whole run:"]
    for name in faults["profiles"]:
        profile = PROFILES[name]
        lines += ["", f"### {name}", "", f"{profile.summary}: {profile.parameters}."]
    totals = faults["totals"]
    lines += ["", "| count | total |", "| --- | ---: |"]
    lines += [f"| {name} | {value} |" for name, value in totals.items() if value]
    return lines


def _sci(value: float | None) -> str:
    """Small squared errors in scientific notation (0.000000 would hide them)."""
    return "n/a" if value is None else f"{value:.3g}"


def _num(value: float | None, digits: int = 4) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"
