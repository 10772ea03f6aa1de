"""Campaign statistics against a hand-computed example, and the CSV round trip."""

import json
import csv
import math

import pytest

from companion.campaign.records import CampaignFileError, TrialRow, append_row, read_rows
from companion.campaign.report import build_report
from companion.campaign.starts import StartPose, body_offset, draw_start, trial_seed
from companion.campaign.summary import summarize

import numpy as np


def _row(trial: int, outcome: str, ex: float, ey: float, eth: float, t: float,
         handover: tuple[float, float, float] = (math.nan,) * 3) -> TrialRow:
    return TrialRow(trial=trial, seed=trial, start_x_m=1.0, start_y_m=-2.0, start_alt_m=7.0,
                    start_yaw_deg=90.0, outcome=outcome, reason="" if outcome == "success" else "timeout",
                    time_s=t, error_x_m=ex, error_y_m=ey, error_theta_rad=eth, setpoints=10,
                    bad_messages=0, watchdog_trips=0, sim_s=30.0, wall_s=2.0,
                    pose_source="ground_truth", handover_error_x_m=handover[0],
                    handover_error_y_m=handover[1], handover_error_theta_rad=handover[2])


def test_summary_matches_hand_computation() -> None:
    rows = [
        _row(0, "success", 0.03, -0.04, 0.01, 20.0),
        _row(1, "success", -0.01, 0.02, -0.03, 24.0),
        _row(2, "success", 0.02, 0.00, 0.02, 30.0),
        _row(3, "failure", math.nan, math.nan, math.nan, math.nan),
    ]
    s = summarize(rows, wall_s=5.0)
    assert (s["trials"], s["success"], s["failure"]) == (4, 3, 1)
    # x: (0.0009 + 0.0001 + 0.0004) / 3 = 0.0014/3
    assert s["error"]["x"]["mse"] == pytest.approx(0.0014 / 3)
    assert s["error"]["x"]["rmse"] == pytest.approx(math.sqrt(0.0014 / 3))
    assert s["error"]["x"]["mean_abs"] == pytest.approx(0.06 / 3)
    # y: (0.0016 + 0.0004 + 0) / 3
    assert s["error"]["y"]["mse"] == pytest.approx(0.002 / 3)
    assert s["error"]["theta"]["mean_abs"] == pytest.approx(0.06 / 3)
    assert s["time_s"] == pytest.approx({"mean": 74 / 3, "median": 24.0, "max": 30.0, "min": 20.0})
    assert s["wall_s"] == 5.0 and s["sim_s"] == 120.0
    assert set(s) == {"trials", "success", "failure", "error", "error_at_handover",
                      "pose_source", "time_s", "wall_s", "sim_s", "faults"}
    assert s["faults"]["profiles"] == [] and not any(s["faults"]["totals"].values())
    assert s["error_at_handover"]["x"]["rmse"] is None  # no trial recorded a hand-over
    assert s["pose_source"] == ["ground_truth"]


def test_handover_errors_are_summarised_over_the_trials_that_have_them() -> None:
    rows = [_row(0, "success", 0.05, 0.0, 0.0, 20.0, handover=(0.03, -0.04, 0.01)),
            _row(1, "success", 0.05, 0.0, 0.0, 20.0, handover=(-0.01, 0.02, 0.0)),
            _row(2, "success", 0.05, 0.0, 0.0, 20.0),  # e.g. from an older campaign
            _row(3, "failure", math.nan, math.nan, math.nan, math.nan, handover=(9.0, 9.0, 9.0))]
    s = summarize(rows, wall_s=1.0)["error_at_handover"]
    assert s["x"]["mse"] == pytest.approx((0.0009 + 0.0001) / 2)
    assert s["y"]["mean_abs"] == pytest.approx(0.03)


def test_rows_round_trip_and_torn_last_line_is_dropped(tmp_path) -> None:
    rows = [_row(1, "success", 0.01, 0.02, 0.003, 21.5), _row(0, "failure", math.nan, math.nan,
                                                               math.nan, math.nan)]
    for row in rows:
        append_row(tmp_path, row)
    with (tmp_path / "trials.csv").open("a") as handle:
        handle.write("2,99,1.0")  # an interrupted write
    back = read_rows(tmp_path)
    assert [r.trial for r in back] == [0, 1]
    assert back[1].error_y_m == pytest.approx(0.02) and back[1].outcome == "success"
    assert math.isnan(back[0].error_x_m) and back[0].reason == "timeout"


def test_a_row_appended_after_a_torn_line_starts_a_line_of_its_own(tmp_path) -> None:
    append_row(tmp_path, _row(0, "success", 0.01, 0.02, 0.003, 21.5))
    with (tmp_path / "trials.csv").open("a") as handle:
        handle.write("1,3964924996,4.2")  # the first bytes of trial 1, then the process died
    append_row(tmp_path, _row(1, "success", 0.03, 0.04, 0.001, 19.0))
    append_row(tmp_path, _row(2, "success", 0.05, 0.06, 0.002, 18.0))
    assert [(r.trial, r.error_x_m) for r in read_rows(tmp_path)] == [
        (0, pytest.approx(0.01)), (1, pytest.approx(0.03)), (2, pytest.approx(0.05))]


def test_a_torn_last_line_whose_fields_look_whole_is_not_a_row(tmp_path) -> None:
    append_row(tmp_path, _row(0, "success", 0.01, 0.02, 0.003, 21.5))
    append_row(tmp_path, _row(1, "success", 0.03, 0.04, 0.001, 19.0))
    path = tmp_path / "trials.csv"
    path.write_bytes(path.read_bytes()[:-3])   # cut inside the last field of trial 1
    assert [r.trial for r in read_rows(tmp_path)] == [0]
    append_row(tmp_path, _row(1, "success", 0.03, 0.04, 0.001, 19.0))
    assert [r.trial for r in read_rows(tmp_path)] == [0, 1]


def test_a_trials_csv_of_an_earlier_version_is_read_and_upgraded_on_append(tmp_path) -> None:
    """Written before the fault columns existed: read with them at their defaults, and the
    file rewritten with today's columns before a resumed campaign appends to it."""
    from companion.campaign.records import COLUMNS

    old_columns = COLUMNS[:COLUMNS.index("faults")]
    row = _row(0, "success", 0.01, 0.02, 0.003, 21.5)
    with (tmp_path / "trials.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(old_columns)
        writer.writerow([getattr(row, c) for c in old_columns])
    (back,) = read_rows(tmp_path)
    assert (back.trial, back.error_x_m, back.faults, back.ended_on_ground) == (0, 0.01, "", -1)
    append_row(tmp_path, _row(1, "failure", math.nan, math.nan, math.nan, math.nan))
    assert (tmp_path / "trials.csv").read_text().splitlines()[0] == ",".join(COLUMNS)
    assert [r.trial for r in read_rows(tmp_path)] == [0, 1]


def test_a_malformed_row_inside_the_file_is_an_error_not_a_silent_loss(tmp_path) -> None:
    append_row(tmp_path, _row(0, "success", 0.01, 0.02, 0.003, 21.5))
    with (tmp_path / "trials.csv").open("a") as handle:
        handle.write("1,2,3\n")
    append_row(tmp_path, _row(2, "success", 0.03, 0.04, 0.001, 19.0))
    with pytest.raises(CampaignFileError, match="wrong number of fields"):
        read_rows(tmp_path)


def test_report_writes_summary_plots_and_tables(tmp_path) -> None:
    for i in range(3):
        append_row(tmp_path, _row(i, "success", 0.01 * i, -0.01, 0.002, 20.0 + i))
    summary = build_report(tmp_path, wall_s=3.0)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    report = (tmp_path / "report.md").read_text()
    assert "| success | 3 | 100 | 100 | 100 |" in report and "43.02" in report
    for png in ("starts.png", "trajectories.png", "errors.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"


def test_trial_seeds_and_starts_follow_the_paper_distribution() -> None:
    assert trial_seed(7, 3) == trial_seed(7, 3) != trial_seed(7, 4)
    for trial in range(200):
        s = draw_start(np.random.default_rng(trial_seed(1, trial)))
        assert 5.0 <= s.altitude_m <= 10.0
        forward, right = body_offset(s)
        assert abs(forward) <= s.altitude_m / 3 + 1e-9 and abs(right) <= s.altitude_m / 2 + 1e-9
        assert 0.0 <= s.yaw_deg < 360.0


@pytest.mark.parametrize("text", ["1,2,3", "a,b,c,d", "0,0,0.5,0", "1,2,3,4,5"])
def test_bad_start_is_a_value_error(text: str) -> None:
    with pytest.raises(ValueError, match="start"):
        StartPose.parse(text)


def test_every_start_sees_the_pad_centre() -> None:
    from sitl.camera import Camera, CameraParams
    from sitl.pose import Pose
    from sitl.world import World, WorldParams

    camera = Camera(CameraParams(), World(WorldParams.clean()))
    for trial in range(300):
        s = draw_start(np.random.default_rng(trial_seed(2, trial)))
        pose = Pose.from_cli(s.north_m, s.east_m, s.altitude_m, s.yaw_deg)
        assert camera.ground_truth(pose) is not None, s
