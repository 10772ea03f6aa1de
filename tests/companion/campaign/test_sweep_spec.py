"""A sweep's spec: its cells, their seeds, and the one-line errors before any trial flies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from companion.campaign.records import TrialRow
from companion.campaign.runner import CampaignConfig, plan_trials
from companion.campaign.sweep import SweepSpecError, cell_config, cell_seed, parse_spec
from companion.campaign.sweep_report import metric_with_interval, plot_sweep, wilson
from companion.cli import main

ISSUE_SPEC = """
seed = 1
trials = 3            # per cell
[grid]
"controller.k1_xy" = [1.2, 1.8]
"controller.dwell_s" = [0.5, 1.0]
"""
BASE = CampaignConfig(workers=1)


def test_a_grid_is_every_combination_of_its_values_in_the_order_given() -> None:
    spec = parse_spec(ISSUE_SPEC)
    assert spec.seed == 1 and spec.trials == 3
    assert spec.parameters == ("controller.k1_xy", "controller.dwell_s")
    assert [dict(c.values) for c in spec.cells] == [
        {"controller.k1_xy": 1.2, "controller.dwell_s": 0.5},
        {"controller.k1_xy": 1.2, "controller.dwell_s": 1.0},
        {"controller.k1_xy": 1.8, "controller.dwell_s": 0.5},
        {"controller.k1_xy": 1.8, "controller.dwell_s": 1.0}]
    config = cell_config(spec, spec.cells[3], BASE)
    assert config.trials == 3
    assert dict(config.rig.controller) == {"k1_xy": 1.8, "dwell_s": 1.0}
    assert config.rig.controller_config().k1_xy == 1.8


def test_rig_start_and_fixed_keys_reach_the_cells_campaign() -> None:
    spec = parse_spec("""
        trials = 2
        [fixed]
        "rig.autopilot" = "ardupilot"
        "start.altitude_min_m" = 6
        "start.altitude_max_m" = 7
        [grid]
        "rig.frame_rate_hz" = [15, 30]
        "rig.faults" = ["", "frame-drops"]
        "rig.wind_m_s" = [2]
    """)
    assert len(spec.cells) == 4
    config = cell_config(spec, spec.cells[1], BASE)
    assert config.rig.autopilot == "ardupilot" and config.rig.frame_rate_hz == 15.0
    assert config.rig.faults == "frame-drops" and config.rig.wind_m_s == 2.0
    assert config.altitude_range_m == (6.0, 7.0)
    assert all(6.0 <= t.start.altitude_m <= 7.0 for t in plan_trials(config))


@pytest.mark.parametrize(("text", "message"), [
    ('[grid]\n"controller.k1" = [1.0]', "unknown controller setting 'k1'"),
    ('[grid]\n"camera.fps" = [10]', "unknown key 'camera.fps'"),
    ('[grid]\n"controller.k1_xy" = ["fast"]', "'controller.k1_xy'.*must be a number"),
    ('[grid]\n"rig.clean" = [1]', "'rig.clean' must be a bool"),
    ('[grid]\n"controller.k1_xy" = 1.2', r"\[grid\] 'controller.k1_xy' must be a list"),
    ('[grid]\n"controller.k1_xy" = [-1.0]', "k1_xy must be a finite number > 0"),
    ('[grid]\n"rig.estimator" = ["perfect"]', "cell rig.estimator='perfect': estimator must be"),
    ('[grid]\n"rig.faults" = ["hail"]', "unknown fault profile 'hail'"),
    ('trials = 0', "trials must be a whole number >= 1"),
    ('seed = "one"', "seed must be a whole number"),
    ('cells = 3', "unknown top-level key 'cells'"),
    ('[grid]\n"controller.k1_xy" = [1.0]\n[random]\nsamples = 2', "either \\[grid\\] or \\[random\\]"),
    ('[fixed]\n"controller.k1_xy" = 1.0\n[grid]\n"controller.k1_xy" = [1.0]', "both fixed and varied"),
    ('[random]\n"controller.k1_xy" = {low = 1.0, high = 2.0}', r"\[random\] samples must be"),
    ('[random]\nsamples = 2\n"controller.k1_xy" = {low = 2.0, high = 1.0}', "low first"),
    ('trials = [', "not valid TOML"),
])
def test_a_bad_spec_is_refused_naming_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(SweepSpecError, match=message):
        parse_spec(text)


def test_the_command_refuses_a_bad_spec_in_one_line_before_anything_flies(
        tmp_path: Path, capsys) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text('[grid]\n"controller.k1_xy" = ["fast"]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'controller.k1_xy'" in err
    assert not (tmp_path / "out").exists()
    assert main(["sweep", str(tmp_path / "missing.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_random_samples_follow_the_seed_and_stay_in_their_ranges() -> None:
    text = """
        seed = {seed}
        [random]
        samples = 20
        "controller.k1_xy" = {{low = 0.8, high = 1.6}}
        "rig.faults" = ["", "frame-drops"]
    """
    a, b, c = (parse_spec(text.format(seed=s)) for s in (4, 4, 5))
    assert [x.values for x in a.cells] == [x.values for x in b.cells]
    assert [x.values for x in a.cells] != [x.values for x in c.cells]
    gains = [dict(x.values)["controller.k1_xy"] for x in a.cells]
    assert all(0.8 <= g <= 1.6 for g in gains) and len(set(gains)) == 20
    assert {dict(x.values)["rig.faults"] for x in a.cells} == {"", "frame-drops"}


def test_a_cells_seed_follows_its_values_not_its_place_and_a_campaign_keeps_its_own() -> None:
    forward = parse_spec('seed = 3\n[grid]\n"controller.k1_xy" = [1.0, 1.5]')
    backward = parse_spec('seed = 3\n[grid]\n"controller.k1_xy" = [1.5, 1.0]')
    assert cell_seed(3, forward.cells[0]) == cell_seed(3, backward.cells[1])
    assert cell_seed(3, forward.cells[0]) != cell_seed(3, forward.cells[1])
    assert cell_seed(3, forward.cells[0]) != cell_seed(4, forward.cells[0])
    one_cell = parse_spec("seed = 3\ntrials = 5")  # no parameters: a campaign
    assert len(one_cell.cells) == 1
    config = cell_config(one_cell, one_cell.cells[0], BASE)
    assert plan_trials(config) == plan_trials(CampaignConfig(trials=5, seed=3, workers=1))


@pytest.mark.parametrize(("k", "n", "low", "high"), [
    (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0), (7, 10, 0.3968, 0.8922), (98, 100, 0.9300, 0.9945)])
def test_the_wilson_interval_is_the_textbook_one(k: int, n: int, low: float, high: float) -> None:
    rate, lo, hi = wilson(k, n)
    assert rate == k / n
    assert lo == pytest.approx(low, abs=5e-4) and hi == pytest.approx(high, abs=5e-4)


def test_engine_options_that_do_not_go_together_are_one_line_errors(tmp_path: Path,
                                                                    capsys) -> None:
    out = tmp_path / "campaign"
    assert main(["campaign", "--scheduler", "tcp://127.0.0.1:8786", "--out", str(out)]) == 2
    assert "--scheduler goes with --engine dask" in capsys.readouterr().err
    assert main(["campaign", "--engine", "dask", "--view", "127.0.0.1:0", "--out", str(out)]) == 2
    assert "--engine local" in capsys.readouterr().err
    assert not out.exists()


def _row(trial: int, ok: bool, error: float, time_s: float) -> TrialRow:
    return TrialRow(trial=trial, seed=trial, start_x_m=0.0, start_y_m=0.0, start_alt_m=6.0,
                    start_yaw_deg=0.0, outcome="success" if ok else "failure",
                    reason="" if ok else "timeout", time_s=time_s, error_x_m=error,
                    error_y_m=-error, error_theta_rad=0.001, setpoints=1, bad_messages=0,
                    watchdog_trips=0, sim_s=30.0, wall_s=3.0)


@pytest.mark.parametrize("grid", [
    '"controller.k1_xy" = [1.0, 1.5, 2.0]',                                  # lines
    '"controller.k1_xy" = [1.0, 1.5]\n"rig.faults" = ["", "frame-drops"]',   # heatmaps
    '"controller.k1_xy" = [1.0, 1.5]\n"rig.clean" = [true, false]\n"controller.dwell_s" = [0.5]',
])
def test_the_sweep_figure_is_drawn_for_one_two_and_more_parameters(tmp_path: Path,
                                                                    grid: str) -> None:
    spec = parse_spec(f"trials = 4\n[grid]\n{grid}")
    rows = [[_row(t, t != 3 or c % 2 == 0, 0.01 * (c + 1) * (t - 1.5), 14.0 + c + t)
             for t in range(4)] for c in range(len(spec.cells))]
    plot_sweep(spec, rows, tmp_path / "sweep.png")
    assert (tmp_path / "sweep.png").stat().st_size > 10_000


def test_a_cells_interval_holds_its_metric(tmp_path: Path) -> None:
    rows = [_row(t, t != 0, 0.02 * (t - 2), 15.0 + t) for t in range(10)]
    rng = np.random.default_rng(1)
    rate, low, high = metric_with_interval("success_rate", rows, rng)
    assert rate == 0.9 and low < 0.9 < high
    rmse, low, high = metric_with_interval("rmse_x_m", rows, rng)
    assert rmse == pytest.approx(np.sqrt(np.mean([(0.02 * (t - 2)) ** 2 for t in range(1, 10)])))
    assert low <= rmse <= high
    mean, low, high = metric_with_interval("mean_time_s", rows, rng)
    assert mean == pytest.approx(np.mean([15.0 + t for t in range(1, 10)])) and low < mean < high
