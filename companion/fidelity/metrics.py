"""Figures of a recorded experiment (:mod:`companion.fidelity.experiments`), and how close two
recordings of the same experiment must be for the built-in vehicle to stand in for a SITL.

Steps, on the autopilot's *estimate* (its control; yaw rate on the truth): ``lag_s`` (to 10 % of
the command), ``rise_s`` (to 63 %), ``overshoot`` (peak beyond the command, as a fraction of
it), ``final`` (mean over the hold's last second, as a fraction), ``stop_s`` (from the release
until under 37 % of where it was).
Small corrections, on the estimate as the steps (the truth adds the estimator's errors, which
the hover measures), per horizontal axis then averaged:
``small_gain`` (least-squares amplitude of the response, as a fraction of the command, at the
best lag) and ``small_lag_s`` (the lag of best correlation, 0-1.5 s).
Hover, truth against estimate (the estimator): ``velocity_error_m_s`` (rms per horizontal
axis), ``vertical_velocity_error_m_s``, ``velocity_error_corr_s`` (1/e correlation time),
``position_error_change_m`` (rms change of the horizontal position error over 1.5 s, per axis:
what a position hold moves the true vehicle in the time of a landing), ``yaw_error_rad`` (rms).
Land, true: ``descent_m_s`` (median sink rate from 0.8 to 0.2 m), ``touchdown_s`` (land command
to ground contact), ``drift_m`` (horizontal distance covered meanwhile).
Setpoint loss, on the estimate: ``stop_s`` (stream stopped -> under 0.2 m/s), ``coast_m``
(distance covered meanwhile), ``mode_change_s`` (stream stopped -> first new mode; None if it
kept its mode). Boot: ``armed_s``, the autopilot's own time since boot at the first arming.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.fidelity.experiments import HOLD_S, correction_command

# Per figure: (absolute, relative) tolerance; a pair of values agrees within the larger.
TOLERANCES: dict[str, tuple[float, float]] = {
    "lag_s": (0.15, 0.0),
    "rise_s": (0.25, 0.35),
    "overshoot": (0.15, 0.0),
    "final": (0.10, 0.0),
    "stop_s": (0.3, 0.35),
    "small_gain": (0.15, 0.0),
    "small_lag_s": (0.1, 0.0),
    "velocity_error_m_s": (0.03, 0.5),
    "vertical_velocity_error_m_s": (0.03, 0.5),
    "velocity_error_corr_s": (1.0, 0.5),
    "position_error_change_m": (0.03, 0.5),
    "yaw_error_rad": (0.02, 0.5),
    "descent_m_s": (0.1, 0.2),
    "touchdown_s": (0.6, 0.3),
    "drift_m": (0.2, 0.5),          # ArduCopter: 0.07 and 0.27 m in two recordings
    "coast_m": (0.5, 0.35),
    "mode_change_s": (1.0, 0.3),    # the mode is seen in 1 Hz HEARTBEATs
    "armed_s": (1.0, 0.3),
}
_STOPPED_M_S = 0.2
_SETTLE_S = 2.0             # corrections: read from this long after they began
_LAGS_S = np.arange(0.0, 1.5, 0.02)
_GROUND_M = 0.08
_CHANGE_WINDOW_S = 1.5


@dataclass(frozen=True, slots=True)
class Comparison:
    experiment: str
    figure: str
    recorded: float | None
    replayed: float | None
    tolerance: float

    @property
    def agrees(self) -> bool:
        if self.recorded is None or self.replayed is None:
            return self.recorded is None and self.replayed is None
        return abs(self.recorded - self.replayed) <= self.tolerance


def _columns(experiment: dict, names: list[str]) -> dict[str, np.ndarray]:
    rows = experiment["rows"]
    return {name: np.array([row[i] for row in rows], dtype=object if name == "mode" else float)
            for i, name in enumerate(names)}


def _first(t: np.ndarray, mask: np.ndarray) -> float | None:
    hits = np.flatnonzero(mask)
    return float(t[hits[0]]) if hits.size else None


def _since(value: float | None, origin: float) -> float | None:
    return None if value is None else round(value - origin, 3)


def step_figures(experiment: dict, names: list[str]) -> dict[str, float | None]:
    data = _columns(experiment, names)
    response = experiment["response"]
    t = data["t_s"]
    y = data["true_yaw_rate_rad_s"] if response == "yaw_rate_rad_s" else data[f"est_{response}"]
    command = max(experiment["command"], key=abs)
    step, release = experiment["step_at_s"], experiment["release_at_s"]
    before = (t >= step - 0.4) & (t < step)
    baseline = float(np.mean(y[before])) if before.any() else 0.0
    fraction = (y - baseline) / command
    hold = (t >= step) & (t < release)
    late = (t >= release - 1.0) & (t < release)
    final = float(np.mean(fraction[late]))
    after = t >= release
    at_release = float(fraction[after][0]) if after.any() else final
    return {
        "lag_s": _since(_first(t, hold & (fraction >= 0.1)), step),
        "rise_s": _since(_first(t, hold & (fraction >= 0.63)), step),
        "overshoot": round(max(0.0, float(np.max(fraction[hold])) - 1.0), 3),
        "final": round(final, 3),
        "stop_s": _since(_first(t, after & (fraction <= 0.37 * at_release)), release),
    }


def _correlation_time(x: np.ndarray, dt: float) -> float:
    x = x - x.mean()
    if not np.any(x):
        return 0.0
    acf = np.correlate(x, x, "full")[len(x) - 1:]
    below = np.flatnonzero(acf < acf[0] / math.e)
    return float(below[0] * dt) if below.size else float(len(x) * dt)


def hover_figures(experiment: dict, names: list[str]) -> dict[str, float | None]:
    data = _columns(experiment, names)
    t = data["t_s"]
    dt = float(np.median(np.diff(t)))
    error = {q: data[f"est_{q}"] - data[f"true_{q}"] for q in (
        "forward_m_s", "right_m_s", "down_m_s", "north_m", "east_m")}
    horizontal = np.concatenate([error["forward_m_s"], error["right_m_s"]])
    k = max(1, round(_CHANGE_WINDOW_S / dt))
    changes = np.concatenate([error[q][k:] - error[q][:-k] for q in ("north_m", "east_m")])
    yaw = np.angle(np.exp(1j * (data["est_yaw_rad"] - data["true_yaw_rad"])))
    return {
        "velocity_error_m_s": round(float(np.sqrt(np.mean(horizontal ** 2))), 3),
        "vertical_velocity_error_m_s": round(float(np.sqrt(np.mean(error["down_m_s"] ** 2))), 3),
        "velocity_error_corr_s": round(float(np.mean([
            _correlation_time(error[q], dt) for q in ("forward_m_s", "right_m_s")])), 2),
        "position_error_change_m": round(float(np.sqrt(np.mean(changes ** 2))), 3),
        "yaw_error_rad": round(float(np.sqrt(np.mean((yaw - yaw.mean()) ** 2))), 4),
    }


def land_figures(experiment: dict, names: list[str]) -> dict[str, float | None]:
    data = _columns(experiment, names)
    t, alt = data["t_s"], data["true_altitude_m"]
    sinking = (alt < 0.8) & (alt > 0.2)
    ground = _first(t, alt <= _GROUND_M)
    end = np.flatnonzero(t <= (ground if ground is not None else t[-1]))[-1]
    drift = math.hypot(data["true_north_m"][end] - data["true_north_m"][0],
                       data["true_east_m"][end] - data["true_east_m"][0])
    return {"descent_m_s": round(float(np.median(data["true_down_m_s"][sinking])), 3)
            if sinking.any() else None,
            "touchdown_s": _since(ground, float(t[0])),
            "drift_m": round(drift, 3)}


def loss_figures(experiment: dict, names: list[str]) -> dict[str, float | None]:
    data = _columns(experiment, names)
    t, stopped_at = data["t_s"], experiment["stream_stopped_at_s"]
    speed = np.hypot(data["est_forward_m_s"], data["est_right_m_s"])
    after = t >= stopped_at
    stop = _first(t, after & (speed < _STOPPED_M_S))
    end = np.flatnonzero(t <= (stop if stop is not None else t[-1]))[-1]
    start = np.flatnonzero(after)[0]
    modes = data["mode"]
    changed = _first(t, after & (modes != modes[start]))
    return {"stop_s": _since(stop, stopped_at),
            "coast_m": round(math.hypot(data["est_north_m"][end] - data["est_north_m"][start],
                                        data["est_east_m"][end] - data["est_east_m"][start]), 3),
            "mode_change_s": _since(changed, stopped_at)}


def correction_figures(experiment: dict, names: list[str]) -> dict[str, float | None]:
    data = _columns(experiment, names)
    t = data["t_s"]
    start = experiment["start_at_s"]
    window = t >= start + _SETTLE_S
    if window.sum() < 25:
        return {"small_gain": None, "small_lag_s": None}
    gains, lags = [], []
    for axis, response in enumerate(("est_forward_m_s", "est_right_m_s")):
        tw = t[window]
        command = np.array([correction_command(ti - start)[axis] for ti in tw])
        best = max(_LAGS_S, key=lambda lag: float(np.dot(
            np.interp(tw + lag, t, data[response]), command)))
        moved = np.interp(tw + best, t, data[response])
        gains.append(float(np.dot(moved, command) / np.dot(command, command)))
        lags.append(float(best))
    return {"small_gain": round(float(np.mean(gains)), 3),
            "small_lag_s": round(float(np.mean(lags)), 3)}


_FIGURES = {"step": step_figures, "corrections": correction_figures, "hover": hover_figures,
            "land": land_figures, "loss": loss_figures}


def figures(recording: dict) -> dict[str, dict[str, float | None]]:
    """Every experiment's figures, by experiment name (``boot``: ``armed_s``)."""
    names = recording["columns"]
    found = {name: _FIGURES[experiment["kind"]](experiment, names)
             for name, experiment in recording["experiments"].items()}
    found["boot"] = {"armed_s": recording["boot"].get("armed_s")}
    return found


def _group(name: str) -> str:
    """The group an experiment's figures are pooled in: one run of a step is one sample of
    a drifting autopilot (PX4 SIH's right step at 4 m never reached 63 %, at 9 m it did in
    1.3 s), so the steps of one axis at both heights, and forward with right, count as one."""
    kind = name.split("_at_")[0]
    return {"forward": "horizontal_steps", "right": "horizontal_steps", "down": "down_steps",
            "yaw_rate": "yaw_steps"}.get(kind, name)


def group_figures(found: dict[str, dict[str, float | None]]) -> dict[str, dict[str, float | None]]:
    """:func:`figures`, the median of each :func:`_group`; a step that never rose counts as
    rising at the end of its hold."""
    pooled: dict[str, dict[str, list[float | None]]] = {}
    for name, values in found.items():
        group = pooled.setdefault(_group(name), {})
        for figure, value in values.items():
            if value is None and figure == "rise_s":
                value = HOLD_S
            group.setdefault(figure, []).append(value)
    return {group: {figure: (None if any(v is None for v in values)
                             else round(float(np.median(values)), 3))
                    for figure, values in pooled_figures.items()}
            for group, pooled_figures in pooled.items()}


def compare(recorded: dict, replayed: dict) -> list[Comparison]:
    """Group by group (:func:`group_figures`), the recording of a real SITL against a replay
    on the built-in one."""
    ours = group_figures(figures(replayed))
    rows = []
    for name, theirs in group_figures(figures(recorded)).items():
        for figure, value in theirs.items():
            other = ours.get(name, {}).get(figure)
            absolute, relative = TOLERANCES[figure]
            scale = abs(value) if value is not None else 0.0
            rows.append(Comparison(name, figure, value, other, max(absolute, relative * scale)))
    return rows
