"""The launcher's start / wait / reset / stop, run for real: the built-in vehicle as a separate
process (`hil-landing sitl`) through the same code PX4 and ArduPilot SITL go through."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from companion.clock import WallClock
from companion.fc import open_flight_controller
from companion.launch import (LaunchError, LaunchPlan, LaunchTimeout, Launcher, builtin_plan,
                              make_launcher)


def _gone(pid: int, within_s: float = 10.0) -> bool:
    """True once no process ``pid`` exists (it has exited and been reaped)."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        # A zombie still answers kill(0): look at its state.
        try:
            with open(f"/proc/{pid}/stat") as stat:
                if stat.read().split(") ", 1)[1].startswith("Z"):
                    return True
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


def _connected_boot_time_s(url: str) -> float:
    """Connect a real client to the launched vehicle; its time since boot (vehicle's clock)."""
    clock = WallClock()
    with open_flight_controller(url, clock) as fc:
        fc.connect(timeout_s=10.0)
        deadline = time.monotonic() + 5.0
        while fc.telemetry.boot_time_s is None and time.monotonic() < deadline:
            fc.poll()
            time.sleep(0.02)
        return fc.telemetry.boot_time_s


@pytest.mark.parametrize("autopilot, scheme", [("px4", "udpin"), ("ardupilot", "tcp")])
def test_start_wait_stop_on_the_real_link(autopilot: str, scheme: str) -> None:
    launcher = make_launcher("builtin", autopilot=autopilot, boot_timeout_s=30.0)
    assert launcher.fc_url.startswith(f"{scheme}://127.0.0.1:")
    with launcher:
        pid = launcher.pid
        assert launcher.running
        clock = WallClock()
        with open_flight_controller(launcher.fc_url, clock) as fc:
            fc.connect(timeout_s=10.0)
            assert fc.autopilot == autopilot
    assert not launcher.running
    assert _gone(pid)


def test_reset_restarts_from_a_fresh_boot() -> None:
    with make_launcher("builtin", boot_timeout_s=30.0) as launcher:
        first_pid = launcher.pid
        time.sleep(2.0)
        assert _connected_boot_time_s(launcher.fc_url) > 1.5
        launcher.reset()
        assert launcher.starts == 2
        assert launcher.pid != first_pid and _gone(first_pid)
        assert _connected_boot_time_s(launcher.fc_url) < 1.5  # the vehicle booted again


def test_stop_is_a_clean_ctrl_c() -> None:
    launcher = make_launcher("builtin", boot_timeout_s=30.0)
    launcher.start()
    launcher.wait_ready()
    assert launcher.stop() == 0  # `hil-landing sitl` exits 0 on SIGINT
    assert launcher.stop() is None  # already stopped: nothing to do
    launcher.close()


def _python_plan(code: str, url: str = "udpin://127.0.0.1:0",
                 name: str = "test child") -> LaunchPlan:
    return LaunchPlan(name=name, command=(sys.executable, "-c", textwrap.dedent(code)),
                      fc_url=url)


def test_a_child_that_ignores_sigint_is_killed() -> None:
    plan = _python_plan("""
        import signal, sys, time
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("ready", flush=True)
        time.sleep(60)
    """)
    launcher = Launcher(plan, stop_timeout_s=0.5)
    launcher.start()
    time.sleep(0.5)
    pid = launcher.pid
    assert launcher.stop() == -signal.SIGKILL
    assert _gone(pid)


def test_a_companion_started_with_sigint_ignored_still_stops_its_sitl_cleanly() -> None:
    """A background shell job starts with SIGINT ignored, and children inherit that: the
    launcher gives the SITL the default back, so the stop is a Ctrl-C, not a SIGKILL."""
    plan = _python_plan("""
        import signal, time
        print("ignored" if signal.getsignal(signal.SIGINT) is signal.SIG_IGN else "default",
              flush=True)
        time.sleep(60)
    """)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        launcher = Launcher(plan, stop_timeout_s=5.0)
        launcher.start()
    finally:
        signal.signal(signal.SIGINT, previous)
    time.sleep(0.5)
    assert launcher.stop() == -signal.SIGINT


def test_a_child_that_dies_before_its_heartbeat_is_reported_with_its_output() -> None:
    plan = _python_plan("import sys; print('px4: no such airframe'); sys.exit(3)", name="fake px4")
    with pytest.raises(LaunchError, match=r"fake px4 exited with code 3 .*no such airframe"):
        with Launcher(plan, boot_timeout_s=10.0):
            pass


def test_no_heartbeat_is_a_timeout_and_the_child_is_stopped() -> None:
    plan = _python_plan("import time; time.sleep(60)", url="tcp://127.0.0.1:9")
    launcher = Launcher(plan, boot_timeout_s=1.0)
    with pytest.raises(LaunchTimeout, match="no autopilot HEARTBEAT .* within 1 s"):
        launcher.__enter__()
    assert not launcher.running


def test_a_missing_executable_is_a_launch_error() -> None:
    plan = LaunchPlan(name="PX4", command=("/nonexistent/bin/px4",), fc_url="udpin://127.0.0.1:0")
    with pytest.raises(LaunchError, match="cannot start PX4"):
        Launcher(plan).start()


def test_the_sitl_dies_with_its_parent() -> None:
    """No orphans: a companion killed outright (SIGKILL, no clean-up) takes its SITL along."""
    parent = subprocess.Popen([sys.executable, "-c", textwrap.dedent("""
        import sys, time
        from companion.launch import make_launcher
        launcher = make_launcher("builtin")
        launcher.start()
        print(launcher.pid, flush=True)
        time.sleep(60)
    """)], stdout=subprocess.PIPE, text=True)
    try:
        child_pid = int(parent.stdout.readline())
        assert not _gone(child_pid, within_s=0.5)
    finally:
        parent.kill()
        parent.wait()
    assert _gone(child_pid)


def test_builtin_plan_runs_the_cli_sitl_command() -> None:
    plan = builtin_plan("ardupilot", speed_factor=2.0, seed=7, port=5999)
    assert plan.command[1:] == ("-m", "companion.cli", "sitl", "--autopilot", "ardupilot",
                                "--mavlink", "tcpin:127.0.0.1:5999", "--speed-factor", "2",
                                "--seed", "7")
    assert plan.fc_url == "tcp://127.0.0.1:5999"
