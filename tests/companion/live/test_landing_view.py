"""A landing's live messages, from a real trial in this process (campaign workers': in
tests/companion/campaign/test_campaign_e2e.py)."""

from __future__ import annotations

import threading

import pytest

from companion.campaign.starts import StartPose
from companion.live import LiveState
from companion.rig import RigConfig
from companion.session import fly_trial

pytestmark = pytest.mark.slow


def test_a_landing_shows_the_duts_stages_in_order_and_its_frames():
    state = LiveState()
    seen: list[dict] = []
    done = threading.Event()

    def watch() -> None:  # as the page does: poll by number, keep every sample once
        since, version = 0, -1
        while not done.is_set():
            snapshot = state.snapshot(since, version, wait_s=0.2)
            since, version = snapshot["seq"], snapshot["version"]
            seen.extend(snapshot["samples"])

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        result = fly_trial(RigConfig(pace=8.0), StartPose(1.0, 1.0, 4.0, 30.0), view=state)
    finally:
        done.set()
        watcher.join()
    assert result.succeeded
    stages = [s["stage"] for s in seen]
    first = {stage: stages.index(stage) for stage in ("align", "descend", "landed")}
    assert first["align"] == 0 and first["align"] < first["descend"] < first["landed"]
    assert state.snapshot(0)["phase"] == "ended: success"
    assert state.frames_published >= 20
    assert min(s["altitude_m"] for s in seen) < 0.2  # followed down to the ground
    times = [s["t_s"] for s in seen]
    assert times == sorted(times)
