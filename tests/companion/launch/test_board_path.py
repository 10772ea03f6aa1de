"""`--dut /dev/ttyUSB1`: a board on a serial port, frames on the HDMI output (a fullscreen X
window). Checked with a real pty pair standing in for the USB-serial cable, the twin in its own
process (`hil-landing dut`) standing in for the board, and Xvfb standing in for the HDMI screen."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from companion.rig import RigConfig, open_rig
from companion.video import DisplayUnavailableError
from protocol.serial_link import PtyPair


@pytest.fixture
def xvfb():
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt install xvfb)")
    read_fd, write_fd = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write_fd), "-screen", "0",
                               "1280x720x24", "-nolisten", "tcp"],
                              pass_fds=(write_fd,), stderr=subprocess.DEVNULL)
    os.close(write_fd)
    with os.fdopen(read_fd) as pipe:
        number = pipe.readline().strip()
    try:
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


@pytest.fixture
def board():
    """A serial 'board': the twin on the far end of a pty pair; yields the companion's path."""
    with PtyPair() as pair:
        twin = subprocess.Popen([sys.executable, "-m", "companion.cli", "dut", "--serial",
                                 pair.dut_path], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        try:
            yield pair.pc_path
        finally:
            twin.terminate()
            twin.wait(timeout=10)


def test_a_serial_board_with_the_display_output(board: str, xvfb: str, monkeypatch) -> None:
    monkeypatch.setenv("DISPLAY", xvfb)
    with open_rig(RigConfig(dut=board)) as rig:
        rig.dut.start(timeout_s=10.0)           # T111 over the serial line, t:1 back
        assert rig.dut.running
        frame = np.full((720, 1280), 128, dtype=np.uint8)
        rig.dut.push(frame, 0.0, 6.0)           # shown on the (virtual) HDMI screen
        rig.dut.stop(timeout_s=5.0)
        assert not rig.dut.running


def test_a_board_on_a_headless_machine_is_a_clear_error(board: str, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(DisplayUnavailableError, match="DISPLAY is not set"):
        with open_rig(RigConfig(dut=board)):
            pass
