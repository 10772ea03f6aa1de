"""End to end with real parts: the built-in vehicle over its real MAVLink UDP endpoint, the twin in
its own process over a real pty pair, the whole session. These fly whole landings: slow."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from companion import start_hold
from companion.campaign.starts import StartPose
from companion.result import LINK_LOST
from companion.rig import RigConfig
from companion.session import fly_trial

pytestmark = pytest.mark.slow

STARTS = ["3,-2,7,200", "-2,3.5,9,15", "1,1,5.5,300"]


def _assert_landed_on_pad(result) -> None:
    assert result.outcome == "success", result.reason
    assert abs(result.error_x_m) < 0.10 and abs(result.error_y_m) < 0.10
    assert abs(result.error_theta_rad) < 0.05
    assert result.setpoints > 50 and result.time_s > 0


@pytest.mark.parametrize("start", STARTS)
def test_px4_personality_lands_through_twin_process(start: str) -> None:
    result = fly_trial(RigConfig(dut="twin-pty"), StartPose.parse(start), seed=3)
    _assert_landed_on_pad(result)
    assert result.watchdog_trips == 0


@pytest.mark.parametrize("start", STARTS[:2])
def test_ardupilot_personality_lands_through_twin_process(start: str) -> None:
    result = fly_trial(RigConfig(dut="twin-pty", autopilot="ardupilot"), StartPose.parse(start),
                       seed=4)
    _assert_landed_on_pad(result)


def test_killed_twin_mid_descent_holds_then_lands_in_place() -> None:
    rigs = []
    killed_at = []

    def kill_when_descending(status: str) -> None:
        rig = rigs[0]
        pose = rig.vehicle.pose
        if not killed_at and rig.dut.running and pose.altitude_m < 4.0 and "t=" in status:
            killed_at.append(pose)
            rig.twin_process.kill()

    result = fly_trial(RigConfig(dut="twin-pty"), StartPose.parse("2,-1,7,90"), seed=5,
                       on_rig=rigs.append, progress=kill_when_descending)
    assert killed_at, "the vehicle never descended below 4 m"
    vehicle = rigs[0].vehicle
    assert result.outcome == "failure" and result.reason == LINK_LOST
    assert result.watchdog_trips >= 1
    assert vehicle.landed and not vehicle.armed
    drift = math.hypot(vehicle.pose.north_m - killed_at[0].north_m,
                       vehicle.pose.east_m - killed_at[0].east_m)
    assert drift < 1.0, f"drifted {drift:.2f} m after the DUT died"


def test_land_command_prints_one_json_line_and_exits_0() -> None:
    done = subprocess.run([sys.executable, "-m", "companion.cli", "land", "--start", "1,-1,6,30"],
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["outcome"] == "success" and result["reason"] is None
    assert {"frame_to_setpoint", "setpoint_to_mavlink"} <= set(result["latency_ms"])
    assert result["latency_ms"]["frame_to_setpoint"]["median"] > 0
    assert abs(result["error"]["x"]) < 0.10 and abs(result["error"]["y"]) < 0.10


def test_garbage_on_the_serial_line_is_counted_and_the_landing_still_succeeds() -> None:
    rigs = []
    injected = []

    def inject_noise(status: str) -> None:
        rig = rigs[0]
        if rig.dut.running and "t=" in status and len(injected) < 40:
            noise = bytes(range(0, 256, 7)) + b"v:1e9,x\n" + b"zz:" + b"\xff" * 5
            rig.twin_process.inject(noise, toward_pc=True)
            injected.append(len(noise))

    result = fly_trial(RigConfig(dut="twin-pty"), StartPose.parse("-1,2,6,120"), seed=6,
                       on_rig=rigs.append, progress=inject_noise)
    assert len(injected) == 40
    _assert_landed_on_pad(result)
    assert result.bad_messages >= 40


def test_a_land_forged_by_line_noise_high_up_is_not_a_hand_over() -> None:
    """`f:` with one byte corrupted is `l:`, inside a cycle: at 4 m and more that cannot be
    the DUT's hand-over (H_L is 0.9 m), so the companion triggers the DUT again and lands on
    the pad (under the mild faults it once handed over at 5 m and landed 1.5 m off)."""
    rigs, forged = [], []

    class ForgingLine:
        """The in-process twin's line, with the DUT's first f: above 4 m turned into l:."""

        def __init__(self, line) -> None:
            self._line = line

        def write(self, data: bytes) -> None:
            self._line.write(data)

        def read(self, timeout: float) -> bytes:
            data = self._line.read(timeout)
            if not forged and b"f:" in data and rigs[0].vehicle.pose.altitude_m > 4.0:
                forged.append(rigs[0].vehicle.pose.altitude_m)
                data = data.replace(b"f:", b"l:", 1)
            return data

        def close(self) -> None:
            self._line.close()

    def forge(rig) -> None:
        rigs.append(rig)
        rig.dut._link = ForgingLine(rig.dut._link)  # the serial line between PC and twin

    result = fly_trial(RigConfig(), StartPose.parse("-1,2,6,120"), seed=6, on_rig=forge)
    assert forged
    _assert_landed_on_pad(result)
    assert result.dut_retriggers >= 1


def test_pad_out_of_view_at_the_start_is_found_by_the_dut_climbing() -> None:
    """3.6 m north of the pad at 5 m and facing north, the pad is behind the view's edge (as a
    drifting fly-to-start leaves it): the DUT holds, climbs until it sees the pad, then lands."""
    from sitl.camera import Camera, CameraParams
    from sitl.pose import Pose
    from sitl.world import World

    start = StartPose.parse("3.6,0,5,0")
    camera = Camera(CameraParams(), World())
    assert camera.ground_truth(Pose.from_cli(3.6, 0.0, 5.0, 0.0)) is None
    result = fly_trial(RigConfig(), start, seed=3)
    _assert_landed_on_pad(result)


def test_the_trial_starts_where_the_vehicle_truly_is_not_where_its_estimate_believes() -> None:
    """With PX4 SIH's estimator errors the built-in vehicle "arrives" at the start by its
    estimate while truly 1 m elsewhere; the camera sees the truth, so the companion steers by
    it onto the start before the trigger (companion/start_hold.py)."""
    start = StartPose(2.0, -1.5, 7.0, 60.0)
    result = fly_trial(RigConfig(estimator="px4-sih"), start, seed=11)
    at_trigger = result.trajectory[0]
    miss = math.dist((at_trigger.north_m, at_trigger.east_m, at_trigger.altitude_m),
                     (start.north_m, start.east_m, start.altitude_m))
    assert miss <= start_hold.TOLERANCE_M, miss
    assert result.outcome == "success", result.reason  # (the stand-in lands 0.06-0.08 m rms off)
