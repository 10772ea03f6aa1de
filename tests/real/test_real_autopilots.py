"""Landings on the real autopilots' SITLs, through the project's own launchers (opt-in).

Set ``HIL_LANDING_PX4`` to a PX4-Autopilot checkout with ``px4_sitl_default`` built, and/or
``HIL_LANDING_ARDUPILOT`` to an ``arducopter`` SITL binary (docs/real_autopilots.md); without
them these tests skip. Each autopilot flies one campaign (``HIL_LANDING_REAL_TRIALS``, default
10, real time: 8-10 minutes) shared by its tests; the last test holds it to the targets of the
README's real-autopilot table. (Three trials, as before, were mostly chance against targets
set for 20: PX4's RMSE at contact came to 0.127 m over three landings, where 20-trial runs of
the same code give 0.071-0.088 m.) Run them with ``-n 0``: spread over workers, each worker
would fly its own copy of a shared campaign, and the real-time SITLs would slow each other.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from companion.campaign.records import read_rows
from companion.fidelity.metrics import figures

pytestmark = pytest.mark.slow

TRIALS = int(os.environ.get("HIL_LANDING_REAL_TRIALS", "10"))
AUTOPILOTS = {"px4": "HIL_LANDING_PX4", "ardupilot": "HIL_LANDING_ARDUPILOT"}


def _build(autopilot: str) -> str:
    path = os.environ.get(AUTOPILOTS[autopilot])
    if not path:
        pytest.skip(f"set {AUTOPILOTS[autopilot]}=PATH to fly the real {autopilot} SITL")
    return path


def _hil_landing(*argv: str, timeout_s: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "companion.cli", *argv], capture_output=True,
                          text=True, timeout=timeout_s)


@pytest.fixture(scope="module", params=sorted(AUTOPILOTS))
def campaign(request, tmp_path_factory) -> tuple[str, Path]:
    """A short campaign on one real SITL: (autopilot, its output folder)."""
    autopilot = request.param
    path = _build(autopilot)
    out = tmp_path_factory.mktemp(f"campaign_{autopilot}")
    # one SITL at a time, as the README's campaigns fly: two real-time SITLs sharing a 2-core
    # machine slowed ArduCopter's landings to 27-53 s (2026-12-18)
    done = _hil_landing("campaign", f"--{autopilot}", path, "--trials", str(TRIALS),
                        "--workers", "1",
                        "--out", str(out / "c"), timeout_s=600.0 * TRIALS)
    assert done.returncode == 0, done.stderr[-2000:]
    return autopilot, out / "c"


def test_the_launcher_boots_arms_flies_and_the_camera_sees_the_truth(campaign) -> None:
    _, out = campaign
    rows = read_rows(out)
    assert len(rows) == TRIALS
    assert all(row.pose_source == "ground_truth" for row in rows)
    # the hand-over error is measured wherever the DUT said `l:`
    assert all(math.isfinite(row.handover_error_x_m) for row in rows if row.succeeded)


def test_the_landings_meet_the_real_autopilot_targets(campaign) -> None:
    _, out = campaign
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] >= TRIALS - TRIALS // 20, summary["success"]
    for axis in ("x", "y"):
        assert summary["error_at_handover"][axis]["rmse"] <= 0.05
        assert summary["error"][axis]["rmse"] <= 0.10
    assert summary["error"]["theta"]["rmse"] <= 0.035
    assert summary["time_s"]["mean"] <= 25.0


@pytest.mark.parametrize("autopilot", sorted(AUTOPILOTS))
def test_a_fidelity_recording_has_every_experiment(autopilot: str, tmp_path: Path) -> None:
    path = _build(autopilot)
    out = tmp_path / f"{autopilot}.json"
    done = _hil_landing("fidelity", "record", f"--{autopilot}", path, "--out", str(out),
                        timeout_s=900.0)
    assert done.returncode == 0, done.stderr[-2000:]
    found = figures(json.loads(out.read_text()))
    assert {"hover", "land", "setpoint_loss", "boot", "forward_at_4m"} <= set(found)
    rise = found["forward_at_4m"]["rise_s"]
    assert rise is not None and 0.2 < rise < 3.0
    assert not math.isnan(found["boot"]["armed_s"])
