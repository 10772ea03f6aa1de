"""A small campaign end to end, interrupted and resumed, and independent of the worker count."""

from __future__ import annotations

import json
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


def test_interrupted_campaign_resumes_to_the_same_rows(tmp_path: Path) -> None:
    whole = run_campaign(tmp_path / "whole", CONFIG)
    assert whole["trials"] == 3 and whole["success"] == 3
    for name in ("trials.csv", "summary.json", "report.md", "starts.png", "trajectories.png",
                 "errors.png", "trajectories/trial_0000.csv"):
        assert (tmp_path / "whole" / name).exists(), name

    def stop_after_first(row) -> None:
        raise Interrupt

    with pytest.raises(Interrupt):
        run_campaign(tmp_path / "cut", CONFIG, on_trial=stop_after_first)
    assert len(read_rows(tmp_path / "cut")) == 1          # the finished trial was kept
    with pytest.raises(CampaignError, match="--resume"):
        run_campaign(tmp_path / "cut", CONFIG)            # never silently overwritten
    resumed = run_campaign(tmp_path / "cut", CONFIG, resume=True)
    assert _comparable(read_rows(tmp_path / "cut")) == _comparable(read_rows(tmp_path / "whole"))
    assert resumed["error"] == whole["error"]


def test_resume_after_a_torn_line_reflies_the_torn_trial_and_keeps_every_row(tmp_path: Path) -> None:
    """A campaign killed while it wrote a row leaves a torn last line; resumed, the torn trial
    is flown again and every trial ends up with one whole row (summary included)."""
    whole = run_campaign(tmp_path / "whole", CONFIG)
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
    assert _comparable(read_rows(out)) == _comparable(read_rows(tmp_path / "whole"))
    assert resumed["error"] == whole["error"]


def test_results_do_not_depend_on_the_worker_count(tmp_path: Path) -> None:
    one = CampaignConfig(trials=2, seed=12, workers=1)
    run_campaign(tmp_path / "one", one)
    run_campaign(tmp_path / "two", replace(one, workers=2))
    assert _comparable(read_rows(tmp_path / "one")) == _comparable(read_rows(tmp_path / "two"))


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
