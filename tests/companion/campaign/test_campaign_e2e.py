"""A small campaign end to end, interrupted and resumed, and independent of the worker count."""

from __future__ import annotations

import json
import threading
from dataclasses import replace
from pathlib import Path

import pytest

from companion.campaign.records import read_rows
from companion.campaign.runner import CampaignConfig, CampaignError, run_campaign

pytestmark = pytest.mark.slow

CONFIG = CampaignConfig(trials=3, seed=11, workers=1)


class Interrupt(Exception):
    pass


def _comparable(rows):
    return [replace(r, wall_s=0.0) for r in rows]


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> tuple[Path, dict]:
    """CONFIG's campaign flown through without a stop: its folder and summary."""
    out = tmp_path_factory.mktemp("campaign") / "whole"
    return out, run_campaign(out, CONFIG)


def test_interrupted_campaign_resumes_to_the_same_rows(tmp_path: Path, whole) -> None:
    whole_out, whole = whole
    assert whole["trials"] == 3 and whole["success"] == 3
    for name in ("trials.csv", "summary.json", "report.md", "starts.png", "trajectories.png",
                 "errors.png", "trajectories/trial_0000.csv"):
        assert (whole_out / name).exists(), name

    def stop_after_first(row) -> None:
        raise Interrupt

    with pytest.raises(Interrupt):
        run_campaign(tmp_path / "cut", CONFIG, on_trial=stop_after_first)
    assert len(read_rows(tmp_path / "cut")) == 1          # the finished trial was kept
    with pytest.raises(CampaignError, match="--resume"):
        run_campaign(tmp_path / "cut", CONFIG)            # never silently overwritten
    resumed = run_campaign(tmp_path / "cut", CONFIG, resume=True)
    assert _comparable(read_rows(tmp_path / "cut")) == _comparable(read_rows(whole_out))
    assert resumed["error"] == whole["error"]


def test_resume_after_a_torn_line_reflies_the_torn_trial_and_keeps_every_row(
        tmp_path: Path, whole) -> None:
    """A campaign killed while it wrote a row leaves a torn last line; resumed, the torn trial
    is flown again and every trial ends up with one whole row (summary included)."""
    whole_out, whole = whole
    out = tmp_path / "torn"

    def stop_after_second(row) -> None:
        if row.trial == 1:
            raise Interrupt

    with pytest.raises(Interrupt):
        run_campaign(out, CONFIG, on_trial=stop_after_second)
    csv_path = out / "trials.csv"
    header, first, second = csv_path.read_bytes().splitlines(keepends=True)
    csv_path.write_bytes(header + first + second[:15])   # trial 1's row cut after 15 bytes
    resumed = run_campaign(out, CONFIG, resume=True)
    assert resumed["trials"] == CONFIG.trials == len(csv_path.read_text().splitlines()) - 1
    assert _comparable(read_rows(out)) == _comparable(read_rows(whole_out))
    assert resumed["error"] == whole["error"]


def test_results_do_not_depend_on_the_worker_count_nor_on_a_live_view(tmp_path: Path,
                                                                       whole) -> None:
    """Two workers, with the live view watching (their messages cross to this process through
    a queue): the same rows as one worker without it, and the view saw the trials fly."""
    from companion.live import LiveState

    state = LiveState("campaign")
    trials: set[str] = set()
    done = threading.Event()

    def watch() -> None:  # as the page does: by number, waiting for what is new
        since, version = 0, -1
        while not done.is_set():
            snapshot = state.snapshot(since, version, wait_s=0.2)
            since, version = snapshot["seq"], snapshot["version"]
            if snapshot["samples"]:
                trials.add(snapshot["trial"])

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        run_campaign(tmp_path / "two", replace(CONFIG, workers=2), view=state)
    finally:
        done.set()
        watcher.join()
    assert _comparable(read_rows(tmp_path / "two")) == _comparable(read_rows(whole[0]))
    assert trials and trials <= {"0", "1", "2"} and state.frames_published > 0
    assert state.snapshot(0)["phase"] == "ended: success"


def test_resume_from_the_cli_keeps_the_campaigns_trials_and_seed(tmp_path: Path, capsys) -> None:
    """`campaign --out DIR --resume` without repeating --trials/--seed carries on the campaign
    that is there (not a default 100-trial one); a different --trials is refused by name."""
    from companion.cli import main

    out = tmp_path / "small"

    def stop_after_first(row) -> None:
        raise Interrupt

    with pytest.raises(Interrupt):
        run_campaign(out, CONFIG, on_trial=stop_after_first)
    assert main(["campaign", "--out", str(out), "--resume", "--workers", "1"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["trials"] == CONFIG.trials and len(read_rows(out)) == CONFIG.trials
    assert main(["campaign", "--out", str(out), "--resume", "--trials", "5"]) == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert "trials 3 there, 5 now" in error and "repeat its options" in error
