"""benchmarks/landing_phases.py on a real recording of a built-in landing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from companion.campaign.starts import StartPose
from companion.rig import RigConfig
from companion.session import fly_trial

SCRIPT = Path(__file__).parents[2] / "benchmarks" / "landing_phases.py"


@pytest.mark.slow
def test_the_phases_of_a_recorded_landing_add_up_to_its_time(tmp_path: Path) -> None:
    folder = tmp_path / "trial_0000"
    start = StartPose(1.0, -1.5, 6.0, 120.0)
    result = fly_trial(RigConfig(record=str(folder)), start, seed=4)
    assert result.succeeded
    (tmp_path / "empty").mkdir()  # not a recording: reported, not fatal
    out = subprocess.run([sys.executable, str(SCRIPT), str(folder), str(tmp_path / "empty")],
                         capture_output=True, text=True, check=True,
                         cwd=SCRIPT.parents[1]).stdout
    row = next(line for line in out.splitlines() if line.startswith("trial_0000")).split()
    align, descent, wait, blind, total = map(float, row[1:])
    assert total == pytest.approx(result.time_s, abs=0.05)
    assert align + descent + wait + blind == pytest.approx(total, abs=0.15)
    assert min(align, descent, wait, blind) > 0
    # a 6 m start: most of the descent's 5 m at up to 1.5 m/s, the blind metre at about 1 m/s
    assert 2.0 < descent < 15.0 and 0.3 < blind < 3.0
    assert "empty" in out and "skipped" in out
