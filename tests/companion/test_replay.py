"""Open-loop replay of a recorded landing into the twin: identical replies, and a changed
controller setting shows where it diverges (the check of a new firmware against an old one)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from companion.campaign.starts import StartPose
from companion.cli import main
from companion.recording.replay import RecordingError, load_recording
from companion.rig import RigConfig
from companion.session import fly_trial

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("replay") / "rec"
    result = fly_trial(RigConfig(record=str(folder)), StartPose(0.8, 0.6, 4.0, 20.0), seed=5)
    assert result.succeeded
    return folder


def _summary(capsys) -> dict:
    return json.loads(capsys.readouterr().out)


def test_a_recorded_landing_replays_identically_into_the_twin(recording: Path, capsys) -> None:
    frames, replies = load_recording(recording)
    assert main(["replay", str(recording)]) == 0
    summary = _summary(capsys)
    assert summary["frames"] == len(frames) == len(replies) > 50
    assert summary["identical"] == summary["frames"] and summary["first_divergence"] is None


def test_the_twin_in_its_own_process_replays_identically_too(recording: Path, capsys) -> None:
    assert main(["replay", str(recording), "--dut", "twin-pty"]) == 0
    assert _summary(capsys)["divergent"] == 0


def test_a_changed_controller_setting_shows_its_divergence(recording: Path, capsys) -> None:
    assert main(["replay", str(recording), "--controller", "k1_xy=0.8",
                 "--controller", "k1_height_m_s=2.0"]) == 1
    summary = _summary(capsys)
    assert summary["divergent"] > 0
    first = summary["first_divergence"]
    assert first["recorded"] != first["replayed"] and first["recorded"].startswith("v:")
    # a loose enough tolerance lets the same replay pass
    assert main(["replay", str(recording), "--controller", "k1_xy=0.8",
                 "--tolerance", "10"]) == 0


@pytest.mark.parametrize("argv, needle", [
    (["--controller", "no_such_gain=1"], "unknown controller setting 'no_such_gain'"),
    (["--controller", "k1_xy"], "NAME=VALUE"),
    (["--controller", "k1_xy=fast"], "not a number"),
    (["--controller", "k1_xy=1", "--dut", "twin-pty"], "--dut twin"),
    (["--tolerance", "-1"], "--tolerance"),
])
def test_bad_replay_options_are_one_line_errors(recording: Path, capsys, argv, needle) -> None:
    assert main(["replay", str(recording), *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1


def test_only_lockstep_recordings_with_frames_replay(recording: Path, tmp_path: Path) -> None:
    realtime = tmp_path / "realtime"
    shutil.copytree(recording, realtime)
    meta = json.loads((realtime / "recording.json").read_text())
    (realtime / "recording.json").write_text(json.dumps({**meta, "lockstep": False}))
    with pytest.raises(RecordingError, match="real time"):
        load_recording(realtime)
    with pytest.raises(RecordingError, match="not a recording"):
        load_recording(tmp_path)


def test_a_recording_without_images_says_so(recording: Path, tmp_path: Path, capsys) -> None:
    folder = tmp_path / "no-images"
    shutil.copytree(recording, folder, ignore=shutil.ignore_patterns("frames"))
    meta = json.loads((folder / "recording.json").read_text())
    (folder / "recording.json").write_text(json.dumps({**meta, "frames": False}))
    assert main(["replay", str(folder)]) == 2
    assert "no frame images" in capsys.readouterr().err


def test_show_draws_a_recording_and_refuses_a_folder_that_is_not_one(recording: Path,
                                                                     tmp_path: Path,
                                                                     capsys) -> None:
    import cv2

    picture = tmp_path / "landing.png"
    assert main(["show", str(recording), "--out", str(picture)]) == 0
    assert capsys.readouterr().out.strip() == str(picture)
    image = cv2.imread(str(picture))
    assert image is not None and image.shape[0] > 500 and image.shape[1] > 800
    assert image.std() > 10  # not a blank canvas
    assert main(["show", str(tmp_path)]) == 2
    assert "not a recording" in capsys.readouterr().err
