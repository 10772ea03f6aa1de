"""The built-in vehicle against recordings of the real SITLs (tests/data/fidelity/, made with
`hil-landing fidelity record`; docs/fidelity.md): the same experiments replayed on its PX4 and
ArduPilot personalities give the same figures within the stated tolerances. No SITL needed."""

from __future__ import annotations

import copy
import dataclasses
import math
from pathlib import Path

import pytest

from companion.cli import main
from companion.fidelity import compare, figures, load_recording, replay_on_builtin
from companion.fidelity.experiments import (COLUMNS, CORRECTION_S, HANDOVER_M, HOLD_S, LEAD_S,
                                            RELEASE_S, SAMPLE_HZ, correction_command)
from companion.fidelity.metrics import correction_figures, step_figures
from sitl.vehicle.params import VehicleParams

DATA = Path(__file__).parent.parent / "data" / "fidelity"
RECORDINGS = {"px4": DATA / "px4-1.16.0-sih.json.gz",
              "ardupilot": DATA / "ardupilot-4.7.0-dev.json.gz"}
# Figures the built-in vehicle is known not to match, and why (docs/fidelity.md).
KNOWN_MISSES = {
    # PX4's land from 1 m differs from flight to flight, with how far its altitude estimate is
    # off (0.65 m high in this file): from a true 1 m two recordings sank at 0.52 and 0.26 m/s,
    # drifting 0.20 and 0.10 m; one replay cannot match one sample.
    ("px4", "land", "descent_m_s"),
    ("px4", "land", "touchdown_s"),
    ("px4", "land", "drift_m"),
    # PX4's 0.5 m/s down steps, read on its vertical velocity estimate (off by 0.12-0.22 m/s rms
    # in hover), ended at 0.64-1.18 of the command over eight steps in four recordings, this
    # file holding the two highest (1.18 and 1.13, overshooting 0.34 and 0.24); the built-in
    # one's 0.91 lies inside that spread.
    ("px4", "down_steps", "overshoot"),
    ("px4", "down_steps", "final"),
    # The built-in PX4 answers small corrections later on its estimate (0.54 s with a clean
    # estimate, 0.6-0.7 s with SIH's errors) than PX4 SIH (0.42-0.52 s in four recordings); the
    # gain agrees (0.56 vs 0.53-0.57, once 0.69). Not refitted: the PX4 personality is the
    # default campaign's vehicle.
    ("px4", "corrections", "small_lag_s"),
}


@pytest.fixture(scope="module", params=sorted(RECORDINGS))
def comparison(request):
    autopilot = request.param
    recorded = load_recording(RECORDINGS[autopilot])
    return autopilot, recorded, compare(recorded, replay_on_builtin(autopilot))


@pytest.mark.slow
def test_the_builtin_personality_flies_like_the_recorded_sitl(comparison) -> None:
    autopilot, recorded, rows = comparison
    assert recorded["autopilot"] == autopilot
    off = [f"{r.experiment}.{r.figure}: recorded {r.recorded}, built-in {r.replayed} "
           f"(+/- {r.tolerance:.2f})" for r in rows
           if not r.agrees and (autopilot, r.experiment, r.figure) not in KNOWN_MISSES]
    assert not off, "\n".join(off)
    groups = {r.experiment for r in rows}
    assert {"horizontal_steps", "down_steps", "yaw_steps", "corrections", "hover", "land",
            "setpoint_loss", "boot"} <= groups


@pytest.mark.slow
def test_the_known_misses_are_still_misses(comparison) -> None:
    """A known miss that starts to agree is no longer known: take it off the list."""
    autopilot, _, rows = comparison
    for row in rows:
        if (autopilot, row.experiment, row.figure) in KNOWN_MISSES:
            assert not row.agrees, f"{row.experiment}.{row.figure} agrees now"


def _first_order_step(delay_s: float, tau_s: float) -> dict:
    """A step experiment whose estimate follows the command exactly as delay + first order."""
    rows = []
    total = LEAD_S + HOLD_S + RELEASE_S
    for i in range(int(total * SAMPLE_HZ)):
        t = i / SAMPLE_HZ

        def response(since: float) -> float:
            return 0.0 if since < delay_s else 1.0 - math.exp(-(since - delay_s) / tau_s)

        up = response(t - LEAD_S)
        down = response(t - LEAD_S - HOLD_S)
        values = dict.fromkeys(COLUMNS, 0.0)
        values.update(t_s=t, mode="OFFBOARD", est_forward_m_s=up - down)
        rows.append([values[name] for name in COLUMNS])
    return {"kind": "step", "command": [1.0, 0.0, 0.0, 0.0], "response": "forward_m_s",
            "step_at_s": LEAD_S, "release_at_s": LEAD_S + HOLD_S, "rows": rows}


def test_step_figures_of_a_known_response() -> None:
    found = step_figures(_first_order_step(0.2, 0.5), list(COLUMNS))
    assert found["lag_s"] == pytest.approx(0.2 + 0.5 * math.log(1 / 0.9), abs=0.04)
    assert found["rise_s"] == pytest.approx(0.7, abs=0.04)
    assert found["stop_s"] == pytest.approx(0.7, abs=0.04)
    assert found["overshoot"] == 0.0
    assert found["final"] == pytest.approx(1.0, abs=0.01)


def _corrections_answered(gain: float, lag_s: float) -> dict:
    """A corrections experiment whose estimate answers ``gain`` x the command, ``lag_s`` late."""
    rows = []
    for i in range(int((LEAD_S + CORRECTION_S) * SAMPLE_HZ)):
        t = i / SAMPLE_HZ
        since = t - LEAD_S - lag_s
        forward, right = correction_command(since)[:2] if since >= 0 else (0.0, 0.0)
        values = dict.fromkeys(COLUMNS, 0.0)
        values.update(t_s=t, mode="GUIDED", est_forward_m_s=gain * forward,
                      est_right_m_s=gain * right)
        rows.append([values[name] for name in COLUMNS])
    return {"kind": "corrections", "start_at_s": LEAD_S, "rows": rows}


def test_correction_figures_of_a_known_response() -> None:
    found = correction_figures(_corrections_answered(0.6, 0.44), list(COLUMNS))
    assert found["small_gain"] == pytest.approx(0.6, abs=0.02)
    assert found["small_lag_s"] == pytest.approx(0.44, abs=0.03)
    rows = {(r.experiment, r.figure): r for r in compare(
        {"experiments": {"corrections": _corrections_answered(1.0, 0.6)}, "columns": COLUMNS,
         "boot": {}},
        {"experiments": {"corrections": _corrections_answered(0.6, 0.3)}, "columns": COLUMNS,
         "boot": {}})}
    assert not rows["corrections", "small_gain"].agrees
    assert not rows["corrections", "small_lag_s"].agrees


def test_a_recording_agrees_with_itself_and_not_with_a_slower_vehicle() -> None:
    recorded = load_recording(RECORDINGS["ardupilot"])
    assert all(row.agrees for row in compare(recorded, recorded))
    slower = copy.deepcopy(recorded)
    for name, experiment in slower["experiments"].items():
        if experiment["kind"] == "step":
            slower["experiments"][name] = _first_order_step(0.6, 1.5)
    rows = {(r.experiment, r.figure): r for r in compare(recorded, slower)}
    assert not rows["horizontal_steps", "lag_s"].agrees
    assert not rows["horizontal_steps", "rise_s"].agrees
    assert rows["hover", "velocity_error_m_s"].agrees


def test_a_file_that_is_not_a_recording_is_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "x.json"
    bad.write_text('{"autopilot": "betaflight"}')
    with pytest.raises(ValueError, match="not a fidelity recording"):
        load_recording(bad)
    with pytest.raises(ValueError, match="cannot read"):
        load_recording(tmp_path / "missing.json.gz")


def test_every_recorded_experiment_has_figures() -> None:
    for path in RECORDINGS.values():
        found = figures(load_recording(path))
        assert found["boot"]["armed_s"] > 0
        assert found["hover"]["velocity_error_m_s"] is not None


def test_record_only_some_experiments_and_a_wrong_name_is_one_line(tmp_path: Path,
                                                                   capsys) -> None:
    out = tmp_path / "ap.json"
    assert main(["fidelity", "record", "--autopilot", "ardupilot", "--only", "corrections",
                 "--out", str(out)]) == 0
    recorded = load_recording(out)
    assert list(recorded["experiments"]) == ["corrections"]
    assert figures(recorded)["corrections"]["small_gain"] > 0.5
    capsys.readouterr()
    with pytest.raises(SystemExit) as stopped:
        main(["fidelity", "record", "--only", "steps,wobble", "--out", str(tmp_path / "x.json")])
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert "wobble" in err and "corrections" in err and len(err.strip().splitlines()) == 1


def test_the_hover_heights_are_true_heights_though_the_estimate_is_off() -> None:
    """PX4 SIH's altitude estimate was 0.75 m high near the ground, and a hover at 1 m on it sat
    on the ground; the recorder holds the true height before the land (here an estimate that
    wanders 0.8 m, 1 sigma)."""
    params = dataclasses.replace(VehicleParams.for_autopilot("px4", "default"),
                                 vertical_position_wander_sigma_m=0.8)
    recorded = replay_on_builtin("px4", params=params, only=("land",))
    names = recorded["columns"]
    first = dict(zip(names, recorded["experiments"]["land"]["rows"][0]))
    assert abs(first["est_altitude_m"] - first["true_altitude_m"]) > 0.3  # the estimate is off
    assert abs(first["true_altitude_m"] - HANDOVER_M) < 0.2
