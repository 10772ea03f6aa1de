"""`--dut /dev/ttyUSB1`: a board on a serial port, frames on the HDMI output (a fullscreen X
window). Checked with a real pty pair standing in for the USB-serial cable, the twin in its own
process (`hil-landing dut`) standing in for the board, and Xvfb standing in for the HDMI screen."""

from __future__ import annotations

import subprocess
import sys

import pytest

from companion.rig import RigConfig, open_rig
from companion.video import DisplayUnavailableError
from protocol.serial_link import PtyPair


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


BOARD_CHECK = """
import sys

import numpy as np

from companion.rig import RigConfig, open_rig

with open_rig(RigConfig(dut=sys.argv[1])) as rig:
    rig.dut.start(timeout_s=10.0)           # T111 over the serial line, t:1 back
    assert rig.dut.running
    frame = np.full((720, 1280), 128, dtype=np.uint8)
    rig.dut.push(frame, 0.0, 6.0)           # shown on the (virtual) HDMI screen
    rig.dut.stop(timeout_s=5.0)
    assert not rig.dut.running
print("board ok")
"""


def test_a_serial_board_with_the_display_output(board: str, xvfb: str, fresh_python) -> None:
    done = fresh_python(BOARD_CHECK, board, env={"DISPLAY": xvfb})
    assert done.returncode == 0 and "board ok" in done.stdout, done.stderr


def test_a_board_on_a_headless_machine_is_a_clear_error(board: str, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(DisplayUnavailableError, match="DISPLAY is not set"):
        with open_rig(RigConfig(dut=board)):
            pass


def test_a_missing_port_on_a_headless_machine_is_reported_as_the_port(monkeypatch) -> None:
    """The port is opened before the display: its error is the one the user needs."""
    from protocol.errors import HilLandingError

    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(HilLandingError, match="cannot open serial port /dev/ttyNOPE"):
        with open_rig(RigConfig(dut="/dev/ttyNOPE")):
            pass
