"""`hil-landing sitl` as a real process: it announces its link, streams MAVLink, exits cleanly."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from pymavlink import mavutil

from conftest import free_udp_port
from companion.cli import main


def test_sitl_runs_standalone_streams_heartbeats_and_stops_cleanly_on_ctrl_c():
    port = free_udp_port()
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    proc = subprocess.Popen(
        [sys.executable, "-m", "companion.cli", "sitl", "--speed-factor", "2",
         "--mavlink", f"udpout:127.0.0.1:{port}", "--seed", "4"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        assert f"udpout:127.0.0.1:{port}" in first and "px4" in first
        hb = None
        deadline = time.monotonic() + 10
        while hb is None and time.monotonic() < deadline:
            msg = listener.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
            hb = msg if msg is not None and msg.get_srcComponent() == 1 else None
        assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        listener.close()
    assert proc.returncode == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 1 and "stopped at t=" in lines[0] and "disarmed" in lines[0]


def test_sitl_duration_and_bad_arguments(capsys):
    port = free_udp_port()
    assert main(["sitl", "--autopilot", "ardupilot", "--duration", "0.3", "--speed-factor", "5",
                 "--mavlink", f"udpout:127.0.0.1:{port}"]) == 0
    out = capsys.readouterr().out
    assert "ardupilot vehicle" in out and "stopped at t=" in out
    # On TCP the clock waits for a client, as ArduPilot SITL's does.
    assert main(["sitl", "--mavlink", f"tcpin:127.0.0.1:{port}", "--duration", "0.3"]) == 0
    assert "stopped at t=0.0 s" in capsys.readouterr().out
    assert main(["sitl", "--mavlink", "tcp:127.0.0.1:5760"]) == 2
    assert "MAVLink URL" in capsys.readouterr().err
    assert main(["sitl", "--speed-factor", "0"]) == 2
