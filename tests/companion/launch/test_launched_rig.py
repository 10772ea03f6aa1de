"""The rig with a SITL it starts itself, world from telemetry, and the safety defaults for an
autopilot it did not start. End to end: the built-in vehicle in its own process (`--sitl-process`)
through the same launcher and telemetry path as PX4/ArduPilot SITL."""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import pytest

from companion.campaign.records import read_rows
from companion.campaign.runner import CampaignConfig, run_campaign
from companion.campaign.starts import StartPose
from companion.cli import main
from companion.fc import Telemetry
from companion.rig import RigConfig
from companion.session import dut_altitude_m, fly_trial
from sitl.pose import Pose
from sitl.rangefinder import Rangefinder, RangefinderParams

POSE = Pose(north_m=1.0, east_m=0.0, down_m=-6.0)


def test_an_autopilot_we_did_not_start_needs_consent_to_arm(capsys) -> None:
    with pytest.raises(ValueError, match="refusing to arm the autopilot on udpin://127.0.0.1"):
        RigConfig(fc="udpin://127.0.0.1:14540")
    RigConfig(fc="udpin://127.0.0.1:14540", i_understand_this_flies=True)
    RigConfig(launch="builtin")           # ours: no consent needed
    assert main(["land", "--fc", "serial:///dev/ttyACM0:921600"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--i-understand-this-flies" in err


@pytest.mark.parametrize("kwargs, message", [
    ({"launch": "builtin", "fc": "udpin://127.0.0.1:14540", "i_understand_this_flies": True},
     "leave --fc at builtin"),
    ({"launch": "builtin", "lockstep": True}, "--lockstep needs the built-in vehicle"),
    ({"speed_factor": 2.0}, "--speed-factor applies to a SITL the companion starts"),
])
def test_contradictory_rigs_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        RigConfig(**kwargs)


def test_the_duts_altitude_comes_from_distance_sensor_when_the_autopilot_publishes_it() -> None:
    ideal = Rangefinder(RangefinderParams.ideal(), seed=0)
    simulated = ideal.true_distance(POSE)  # the mount sits a little below the centre
    fresh = Telemetry(distance_m=4.25, distance_time_s=10.0)
    assert dut_altitude_m(fresh, POSE, ideal, now=10.3) == 4.25
    invalid = Telemetry(distance_m=None, distance_time_s=10.0)  # e.g. PX4's 65535 cm
    assert dut_altitude_m(invalid, POSE, ideal, now=10.3) is None  # not made up
    stale = Telemetry(distance_m=4.25, distance_time_s=10.0)
    assert dut_altitude_m(stale, POSE, ideal, now=11.0) == pytest.approx(simulated)  # simulated
    assert dut_altitude_m(Telemetry(), POSE, ideal, now=0.0) == pytest.approx(simulated)
    assert dut_altitude_m(None, POSE, ideal, now=0.0) == pytest.approx(simulated)  # in-process


@pytest.mark.slow
def test_land_on_a_sitl_the_rig_starts(tmp_path: Path) -> None:
    rigs = []
    result = fly_trial(RigConfig(launch="builtin"), StartPose.parse("1.5,-1,6,30"), seed=2,
                       on_rig=rigs.append)
    assert result.succeeded, result.reason
    assert abs(result.error_x_m) < 1.0 and abs(result.error_y_m) < 1.0
    launcher = rigs[0].launcher
    assert launcher is not None and not launcher.running        # stopped with the rig
    assert rigs[0].fc.telemetry.distance_time_s is not None     # DISTANCE_SENSOR was published
    age = result.to_json_dict()["latency_ms"]["telemetry_age"]
    assert len(result.telemetry_age_ms) > 100
    assert 0.0 <= age["median"] <= age["p99"] < 1000.0          # fresh telemetry, not frozen
    # In real time the DUT gets the camera's 25 frames a second, each answered, whatever a
    # cycle's work takes (sleeping a whole period after it gave 15.7-18.9 a second on PX4 SITL). The
    # time counts the blind last metre too, where no frame goes to the DUT.
    assert result.setpoints / result.time_s > 19.0


@pytest.mark.slow
def test_a_sitl_that_dies_before_the_landing_begins_is_started_afresh(tmp_path: Path) -> None:
    """The first SITL is killed as the take-off begins (PX4 SIH's sensors once stopped there):
    no landing was tried, so a fresh SITL flies the trial, and the result and its recording say
    so; the failed attempt's recording is kept beside it."""
    rigs = []  # the SITLs' process ids

    def kill_at_take_off(rig) -> None:
        rigs.append(rig.launcher.pid)
        if len(rigs) > 1:
            return
        take_off = rig.fc.takeoff

        def dying(altitude_m: float) -> None:
            os.kill(rig.launcher.pid, signal.SIGKILL)
            take_off(altitude_m)

        rig.fc.takeoff = dying

    record = tmp_path / "trial"
    result = fly_trial(RigConfig(launch="builtin", record=str(record), record_frames=False),
                       StartPose.parse("1,-1,5,30"), seed=3, on_rig=kill_at_take_off)
    assert len(rigs) == 2 and rigs[0] != rigs[1]
    assert result.succeeded, result.reason
    assert result.rig_retries == 1 and result.to_json_dict()["rig_retries"] == 1
    recorded = json.loads((record / "result.json").read_text())
    assert recorded["rig_retries"] == 1 and recorded["wall_s"] == result.to_json_dict()["wall_s"]
    assert (tmp_path / "trial-rig-failure-1").is_dir()


@pytest.mark.slow
def test_campaign_runs_one_sitl_per_worker(tmp_path: Path) -> None:
    """Two workers, each with its own SITL at the same time. Whether two real-time landings
    succeed side by side depends on the machine's load (on 2 busy cores the loop rate drops and
    the pad can be lost), so this checks the mechanics: both trials flew, in parallel."""
    out = tmp_path / "campaign"
    config = CampaignConfig(trials=2, seed=4, workers=2, rig=RigConfig(launch="builtin"))
    run_campaign(out, config)
    rows = read_rows(out)
    assert [row.trial for row in rows] == [0, 1]
    for row in rows:
        assert not row.reason.startswith("error"), row.reason  # the SITL started and flew
        assert row.setpoints > 0
    campaign_wall = json.loads((out / "campaign.json").read_text())["wall_s"]
    assert campaign_wall < 0.8 * sum(row.wall_s for row in rows)  # the two SITLs overlapped
    assert not [p for p in os.listdir("/proc") if p.isdigit() and _is_our_sitl(p)]


def _is_our_sitl(pid: str) -> bool:
    """A `hil-landing sitl` child of this test process still alive (an orphan would be one)."""
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        ppid = int(Path(f"/proc/{pid}/stat").read_text().rsplit(") ", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return False
    return b"sitl" in cmdline and b"companion.cli" in cmdline and ppid in (os.getpid(), 1)
