"""One short landing per fault profile, end to end through the session, and a fault campaign's
records (trials.csv columns, summary totals, report sections, resume)."""

from __future__ import annotations

import csv
import functools
import json

import pytest

from companion.campaign.matrix import matrix_profiles
from companion.campaign.runner import CampaignConfig, run_campaign
from companion.campaign.starts import StartPose
from companion.cli import main
from companion.faults import PROFILES
from companion.result import LandingResult
from companion.rig import RigConfig
from companion.session import fly_trial

START = StartPose(1.0, -0.8, 5.5, 30.0)

# What each profile must have done in a landing (a count that stays 0 means it was not there).
EVIDENCE = {
    "serial-noise": "serial_bytes_corrupted",
    "serial-latency": "serial_lines_delayed",
    "frame-drops": "frames_dropped",
    "video-latency": "frames_delayed",
    "rangefinder": "range_outliers",
    "mavlink-loss": "mavlink_packets_lost",
    "dut-reset": "dut_resets",
}


@functools.cache
def flown(profile: str) -> LandingResult:
    """The trial from START under ``profile``, flown once for every test that looks at it."""
    return fly_trial(RigConfig(faults=profile), START, seed=21)


@pytest.mark.slow
@pytest.mark.parametrize("profile", sorted(EVIDENCE))
def test_lands_under_each_profile_and_counts_what_it_injected(profile):
    result = flown(profile)
    assert result.succeeded, result.reason
    # one landing: handed over inside the land window (it relaxes to 0.10 m), down a few
    # centimetres further (the blind last metre); the profile's RMSE over a campaign is the
    # target (docs/faults.md)
    assert max(abs(e) for e in result.handover_error[:2]) < 0.1
    assert abs(result.error_x_m) < 0.15 and abs(result.error_y_m) < 0.15
    assert result.faults == profile and result.fault_counts[EVIDENCE[profile]] > 0
    others = {v for k, v in EVIDENCE.items() if k != profile} - {EVIDENCE[profile]}
    assert all(result.fault_counts[name] == 0 for name in others)


@pytest.mark.slow
def test_a_dut_that_restarts_mid_descent_is_triggered_again_and_lands():
    result = flown("dut-reset")
    assert result.succeeded, result.reason
    assert result.fault_counts["dut_resets"] == 1 and result.dut_retriggers >= 1
    assert result.watchdog_trips >= 1            # it noticed through the watchdog


@pytest.mark.slow
def test_rangefinder_profile_includes_its_descent_dropout():
    result = flown("rangefinder")
    assert result.succeeded and result.fault_counts["range_dropout_readings"] > 0


@pytest.mark.slow
def test_wind_ends_with_the_vehicle_down_and_near_the_pad():
    result = flown("wind")
    # a landing, or a safe end: never far from where it was flying
    assert result.succeeded or result.reason in ("timeout", "pad_lost"), result.reason
    last = result.trajectory[-1]
    assert last.altitude_m < 0.3 and (last.north_m ** 2 + last.east_m ** 2) ** 0.5 < 3.0


@pytest.mark.slow
def test_fault_campaign_records_counts_totals_and_a_section_per_profile(tmp_path):
    out = tmp_path / "mild"
    summary = run_campaign(out, CampaignConfig(trials=2, seed=3, workers=1,
                                               rig=RigConfig(faults="frame-drops,rangefinder")))
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert [r["faults"] for r in rows] == ["frame-drops+rangefinder"] * 2
    assert summary["faults"]["profiles"] == ["frame-drops", "rangefinder"]
    assert summary["faults"]["totals"]["frames_dropped"] == sum(
        int(r["frames_dropped"]) for r in rows) > 0
    report = (out / "report.md").read_text()
    assert "### frame-drops" in report and "### rangefinder" in report
    assert json.loads((out / "summary.json").read_text())["faults"] == summary["faults"]


def test_faults_command_lists_every_profile_and_a_bad_name_is_one_line(capsys):
    assert main(["faults"]) == 0
    listing = capsys.readouterr().out
    assert all(name in listing for name in [*PROFILES, "mild"])
    with pytest.raises(SystemExit) as stop:
        main(["land", "--faults", "frame-drops,hail"])
    assert stop.value.code == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "'hail'" in error and "serial-noise" in error


def test_the_fault_matrix_has_a_row_for_every_profile_the_rig_can_take():
    # every profile the in-process rig can take (companion-crash needs its own process); each
    # of them lands safely in test_lands_under_each_profile_and_counts_what_it_injected
    assert matrix_profiles(CampaignConfig()) == [
        "none", *(p for p in PROFILES if p != "companion-crash"), "mild"]
    assert "companion-crash" in matrix_profiles(CampaignConfig(rig=RigConfig(launch="builtin")))
    with pytest.raises(ValueError, match="companion-crash"):  # asked for, and impossible here
        matrix_profiles(CampaignConfig(), ["companion-crash"])


@pytest.mark.slow
def test_fault_matrix_runs_the_profiles_and_writes_one_table(tmp_path, capsys):
    out = tmp_path / "matrix"
    # a combination named in --faults is a row of its own, not its profiles' rows
    assert main(["campaign", "--fault-matrix", "--faults", "serial-noise,mild",
                 "--trials", "1", "--workers", "1", "--seed", "4", "--out", str(out)]) == 0
    rows = json.loads((out / "fault_matrix.json").read_text())
    assert [r["profile"] for r in rows] == ["none", "serial-noise", "mild"]
    assert all((out / r["profile"] / "trials.csv").exists() for r in rows)
    table = (out / "fault_matrix.md").read_text()
    assert table.count("\n") == len(rows) + 2 and "| mild | " in table
    for row in rows:
        assert row["safe_ends"] == row["trials"] == 1, row     # nothing flew on
    # a second run without --resume refuses the folder; with it, nothing is flown again
    assert main(["campaign", "--fault-matrix", "--faults", "serial-noise,mild",
                 "--trials", "1", "--out", str(out)]) == 2
    assert main(["campaign", "--fault-matrix", "--faults", "serial-noise,mild",
                 "--resume", "--out", str(out)]) == 0
    assert json.loads((out / "fault_matrix.json").read_text()) == rows
    # a profile this rig cannot take, asked for by name: a one-line error, nothing flown
    assert main(["campaign", "--fault-matrix", "--faults", "companion-crash", "--out",
                 str(tmp_path / "x")]) == 2
    assert "companion-crash" in capsys.readouterr().err.strip().splitlines()[-1]
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_a_killed_companion_leaves_the_autopilot_to_land_near_where_it_died():
    """SIGKILL mid-descent, the built-in vehicle in its own process: its own offboard-loss
    failsafe lands it, disarmed, close to where the companion died."""
    result = fly_trial(RigConfig(launch="builtin", faults="companion-crash"), START, seed=21)
    assert result.reason == "companion_crash" and result.fault_counts["companion_crashes"] == 1
    assert result.ended_on_ground is True and result.fault_to_ground_s < 30.0
    assert result.fault_drift_m < 1.5 and result.end_distance_m < 3.0


def test_companion_crash_needs_the_vehicle_in_its_own_process_and_flies_alone():
    with pytest.raises(ValueError, match="own process"):
        RigConfig(faults="companion-crash")
    with pytest.raises(ValueError, match="alone"):
        RigConfig(launch="builtin", faults="companion-crash,frame-drops")
