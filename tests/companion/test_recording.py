"""Flight recordings, made by real landings on the built-in vehicle and read back with the
tools a user would open them with (pymavlink for the tlog, `hil-landing decode`, OpenCV)."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import cv2
import pytest
from pymavlink import mavutil

from companion.campaign.runner import CampaignConfig, run_campaign
from companion.campaign.starts import StartPose
from companion.cli import main
from companion.rig import RigConfig
from companion.session import fly_trial
from protocol.timed_capture import decode_timed_capture

START = StartPose(1.0, -0.8, 3.5, 30.0)
COMPANION_SYSTEM = 245


def _tlog(path: Path) -> tuple[Counter, Counter, list[float]]:
    """Message types, senders and times of a tlog, as pymavlink reads it."""
    log = mavutil.mavlink_connection(str(path))
    kinds, senders, times = Counter(), Counter(), []
    while (msg := log.recv_match()) is not None:
        kinds[msg.get_type()] += 1
        senders[msg.get_srcSystem()] += 1
        times.append(msg._timestamp)
    log.close()
    return kinds, senders, times


def _serial(path: Path, direction: str | None = None) -> list[dict]:
    with path.open("rb") as stream:
        return list(decode_timed_capture(stream, direction))


@pytest.mark.slow
def test_a_recorded_landing_holds_both_links_the_frames_and_the_result(tmp_path: Path) -> None:
    folder = tmp_path / "rec"
    result = fly_trial(RigConfig(record=str(folder)), START, seed=3)
    assert result.succeeded

    kinds, senders, times = _tlog(folder / "mavlink.tlog")
    # both ways: the autopilot's telemetry, and what the companion sent
    assert kinds["LOCAL_POSITION_NED"] > 100 and kinds["HEARTBEAT"] > 5
    assert kinds["SET_POSITION_TARGET_LOCAL_NED"] >= result.setpoints
    assert senders[COMPANION_SYSTEM] > 0 and senders[1] > 0
    assert times == sorted(times) and 0.9 * result.sim_s < times[-1] - times[0] <= result.sim_s

    records = _serial(folder / "serial.cap")
    velocities = [r for r in records if r["type"] == "velocity"]
    assert records[0] == {"t_s": records[0]["t_s"], "from": "pc", "type": "trigger", "on": False}
    assert any(r["type"] == "land" and r["from"] == "dut" for r in records)
    assert len(velocities) >= result.setpoints
    summaries = [r for r in records if r["type"] == "summary"]
    assert [s["malformed"] for s in summaries] == [0, 0]

    with (folder / "frames.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["frame"]) for r in rows] == list(range(len(rows)))
    assert len(rows) == len(list((folder / "frames").glob("*.png"))) >= len(velocities) - 1
    first = cv2.imread(str(folder / rows[0]["image"]), cv2.IMREAD_UNCHANGED)
    assert first.shape == (720, 1280)
    assert float(rows[0]["altitude_sent_m"]) == pytest.approx(START.altitude_m, abs=0.5)
    assert float(rows[-1]["altitude_sent_m"]) < 1.2  # the last frames: at the hand-over

    assert json.loads((folder / "result.json").read_text()) == json.loads(
        json.dumps(result.to_json_dict()))


class _Interrupt(Exception):
    pass


@pytest.mark.slow
def test_an_interrupted_landing_leaves_a_complete_recording(tmp_path: Path) -> None:
    folder = tmp_path / "rec"

    def ctrl_c_during_the_approach(status: str) -> None:
        if status.startswith("t=  2"):
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fly_trial(RigConfig(record=str(folder), record_frames=False), START,
                  progress=ctrl_c_during_the_approach)
    result = json.loads((folder / "result.json").read_text())
    assert result["outcome"] == "failure" and result["ended_on_ground"]
    kinds, _, _ = _tlog(folder / "mavlink.tlog")
    assert kinds["COMMAND_LONG"] > 0  # the abort's commands (hold, land) are in it
    assert any(r["type"] == "velocity" for r in _serial(folder / "serial.cap", "dut"))
    assert not (folder / "frames").exists()  # frames.csv only, as asked
    meta = json.loads((folder / "recording.json").read_text())
    assert meta["frames"] is False and meta["lockstep"] is True
    assert len((folder / "frames.csv").read_text().splitlines()) > 40


def test_a_recording_never_overwrites_a_folder(tmp_path: Path, capsys) -> None:
    (tmp_path / "precious.txt").write_text("keep me")
    assert main(["land", "--record", str(tmp_path), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["precious.txt"]


@pytest.mark.slow
def test_campaign_record_keeps_one_recording_per_trial(tmp_path: Path) -> None:
    out = tmp_path / "campaign"
    run_campaign(out, CampaignConfig(trials=2, workers=2, record=True))
    for trial in (0, 1):
        folder = out / "recordings" / f"trial_{trial:04d}"
        assert json.loads((folder / "result.json").read_text())["outcome"] == "success"
        assert _tlog(folder / "mavlink.tlog")[0]["HEARTBEAT"] > 0
        assert not (folder / "frames").exists()


def test_decode_reads_a_recordings_serial_capture_from_the_console(tmp_path: Path) -> None:
    from protocol.timed_capture import TimedCaptureWriter

    path = tmp_path / "serial.cap"
    writer = TimedCaptureWriter(path.open("wb"))
    writer.write(0.5, "pc", b"T111")
    writer.write(0.52, "dut", b"t:1\nv:0.1,")  # a line split over two chunks
    writer.write(0.55, "dut", b"0.2,0.3\n")
    writer.write(0.6, "pc", b"Am0")  # the end of the capture cuts a frame
    writer.close()
    lines = subprocess.run([sys.executable, "-m", "companion.cli", "decode", str(path)],
                           capture_output=True, text=True, check=True).stdout.splitlines()
    assert [json.loads(line) for line in lines] == [
        {"t_s": 0.5, "from": "pc", "type": "trigger", "on": True},
        {"t_s": 0.52, "from": "dut", "type": "trigger_ack", "on": True},
        {"t_s": 0.55, "from": "dut", "type": "velocity", "vx": 0.1, "vy": 0.2, "vz": 0.3},
        {"type": "summary", "from": "pc", "messages": 1, "skipped_bytes": 3, "malformed": 1},
        {"type": "summary", "from": "dut", "messages": 2, "skipped_bytes": 0, "malformed": 0},
    ]


def test_a_capture_cut_mid_record_reads_up_to_its_last_whole_record(tmp_path: Path) -> None:
    from protocol.timed_capture import TimedCaptureWriter, read_timed_capture

    path = tmp_path / "serial.cap"
    writer = TimedCaptureWriter(path.open("wb"))
    writer.write(1.0, "dut", b"l:\n")
    writer.write(2.0, "pc", b"T000")
    writer.close()
    path.write_bytes(path.read_bytes()[:-2])  # killed while writing the last record
    with path.open("rb") as stream:
        chunks = list(read_timed_capture(stream))
    assert [(c.t_s, c.sender, c.data) for c in chunks] == [(1.0, "dut", b"l:\n")]


def test_a_raw_capture_still_needs_from(tmp_path: Path, capsys) -> None:
    path = tmp_path / "raw.bin"
    path.write_bytes(b"T111")
    assert main(["decode", str(path)]) == 2
    assert "--from" in capsys.readouterr().err


@pytest.mark.slow
def test_sigterm_ends_a_landing_as_ctrl_c_does_and_keeps_the_recording(tmp_path: Path) -> None:
    import signal

    folder = tmp_path / "rec"
    process = subprocess.Popen(
        [sys.executable, "-m", "companion.cli", "land", "--record", str(folder),
         "--record-no-images", "--progress-lines"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in process.stderr:
            if line.startswith("t=  1"):  # flying on the DUT's setpoints
                process.send_signal(signal.SIGTERM)
                break
        _, err = process.communicate(timeout=120)
    finally:
        process.kill()
    assert process.returncode == 130 and "interrupted" in err
    result = json.loads((folder / "result.json").read_text())
    assert result["outcome"] == "failure" and result["ended_on_ground"]
