"""The twin as a process (`hil-landing dut`) driven over a real pty pair answers the protocol.

The PC side here is raw bytes on the pty and frames on the Unix video socket, so the test checks
the wire exactly; the expected bytes come from the same firmware run in this process.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from protocol.serial_link import PtyPair, SerialLink
from sitl.camera import Camera, CameraParams
from sitl.pose import Pose
from sitl.world import World
from zynq.firmware import default_firmware
from zynq.video import FrameMode, UnixFrameSender, VideoFrame


@pytest.fixture(scope="module")
def frames() -> list[np.ndarray]:
    """Grey frames from the simulated camera: the pad ahead-right, centred, and not in view."""
    camera = Camera(CameraParams(), World(seed=3))
    poses = [Pose.from_cli(-0.6, -0.8, 6.0, 15.0), Pose.from_cli(0.0, 0.0, 5.0, 0.0),
             Pose.from_cli(40.0, 40.0, 6.0, 0.0)]
    return [camera.render_gray(pose) for pose in poses]


class Wire:
    """The PC's end: bytes on the pty, frames on the socket, and line-by-line reading."""

    def __init__(self, link: SerialLink, video: UnixFrameSender) -> None:
        self.link, self.video = link, video
        self._buffer = b""
        self.sent_frames: list[VideoFrame] = []
        self.sent_bytes: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.sent_bytes.append(data)
        self.link.write(data)

    def frame(self, frame: VideoFrame) -> None:
        self.sent_frames.append(frame)
        self.video.send(frame)

    def line(self, timeout_s: float = 10.0) -> bytes:
        deadline = time.monotonic() + timeout_s
        while b"\n" not in self._buffer:
            assert time.monotonic() < deadline, f"no line from the twin (have {self._buffer!r})"
            self._buffer += self.link.read(0.1)
        line, self._buffer = self._buffer.split(b"\n", 1)
        return line + b"\n"


def spawn(tmp_path: Path, pty: PtyPair, *options: str) -> tuple[subprocess.Popen, str]:
    socket_path = str(tmp_path / "video.sock")
    process = subprocess.Popen(
        [sys.executable, "-m", "companion.cli", "dut", "--serial", pty.dut_path,
         "--video", f"unix://{socket_path}", *options],
        stderr=subprocess.PIPE, text=True)
    return process, socket_path


@pytest.fixture(params=["lockstep", "realtime"])
def twin(request, tmp_path: Path) -> Iterator[tuple[Wire, str]]:
    options = ("--lockstep",) if request.param == "lockstep" else ()
    with PtyPair() as pty:
        process, socket_path = spawn(tmp_path, pty, *options)
        video = UnixFrameSender(socket_path)
        try:
            video.connect(timeout_s=20.0)
            with SerialLink.open(pty.pc_path, timeout=0) as link:
                yield Wire(link, video), request.param
        finally:
            video.close()
            process.send_signal(signal.SIGINT)  # Ctrl-C: a clean stop
            _, stderr = process.communicate(timeout=10)
    assert process.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == "hil-landing: interrupted"
    assert not Path(socket_path).exists()  # the socket file is cleaned up


def test_a_requested_stop_ends_the_twin_quietly(tmp_path: Path) -> None:
    """SIGTERM is how the companion (`--dut twin-pty`) stops its twin: exit 0, nothing on
    stderr to suggest a failure, the socket cleaned up (Ctrl-C keeps 130, as above)."""
    with PtyPair() as pty:
        process, socket_path = spawn(tmp_path, pty)
        video = UnixFrameSender(socket_path)
        try:
            video.connect(timeout_s=20.0)
        finally:
            video.close()
            process.terminate()
            _, stderr = process.communicate(timeout=10)
    assert process.returncode == 0, stderr
    assert stderr == ""
    assert not Path(socket_path).exists()


def replay(wire: Wire, mode: FrameMode, frames_before: dict[int, list[VideoFrame]]) -> bytes:
    """What the firmware in this process answers to the same bytes and frames, in the same order.

    ``frames_before[i]``: the frames that reached the twin before the i-th chunk of bytes.
    """
    firmware = default_firmware(mode)
    out = b""
    for i, data in enumerate(wire.sent_bytes):
        for frame in frames_before.get(i, []):
            out += firmware.on_frame(frame)
        out += firmware.on_serial(data)
    return out


def test_twin_process_answers_the_protocol(twin: tuple[Wire, str], frames) -> None:
    wire, mode = twin
    received = b""
    wire.write(b"\x00garbage\r\n")
    wire.write(b"T1")                     # a frame split across writes, then a retry
    wire.write(b"11T111")
    received += wire.line() + wire.line()
    assert received == b"t:1\nt:1\n"
    if mode == "lockstep":
        # Three frames at once: each is processed once, in order, its reply before the next a:.
        for i, image in enumerate(frames):
            wire.frame(VideoFrame(i, 0.1 * i, image))
        order = {3: wire.sent_frames[:]}
        for altitude, figures in [(b"Am06Ac00", b"C183S037"), (b"Am05Ac00", b"C219S044"),
                                  (b"Am06Ac00", b"C183S037")]:
            received += (line := wire.line())
            assert line == b"a:\n"
            wire.write(altitude)
            received += (line := wire.line())
            assert line == b"f:\n"
            wire.write(figures)
            velocity, yaw = wire.line(), wire.line()
            assert velocity.startswith(b"v:") and yaw.startswith(b"y:")
            received += velocity + yaw
    else:
        # Real time: while the first frame's cycle waits for its answers, newer frames replace
        # each other; only the newest gets the next cycle.
        wire.frame(VideoFrame(0, 0.0, frames[0]))
        received += (line := wire.line())
        assert line == b"a:\n"
        for i in (1, 2):
            wire.frame(VideoFrame(i, 0.1 * i, frames[i % 2]))
        time.sleep(1.0)                   # let both reach the twin before the answers do
        for _ in range(2):
            wire.write(b"Am06Ac00")
            received += wire.line()
            wire.write(b"C183S037")
            received += wire.line() + wire.line()
            if _ == 0:
                received += (line := wire.line())
                assert line == b"a:\n"
        order = {3: wire.sent_frames[:1], 4: [wire.sent_frames[2]]}
    wire.write(b"T000")
    received += (line := wire.line())
    assert line == b"t:0\n"
    fw_mode = FrameMode.EVERY if mode == "lockstep" else FrameMode.LATEST
    assert received == replay(wire, fw_mode, order)
    # The first frame went through the real detector: the vehicle, yawed 15 degrees clockwise
    # of the pad's heading, is told to turn back.
    first_yaw = float(received.split(b"y:")[1].split(b"\n")[0])
    assert first_yaw < -1.0


def test_missing_port_is_one_line_and_exit_2(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "companion.cli", "dut", "--serial", str(tmp_path / "ttyNONE")],
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot open serial port" in lines[0], result.stderr


@pytest.mark.parametrize("video, message", [("/dev/video97", "cannot open video source"),
                                            ("nowhere.mp4", "neither unix")])
def test_unusable_video_source_is_one_line_and_exit_2(video: str, message: str) -> None:
    with PtyPair() as pty:
        result = subprocess.run(
            [sys.executable, "-m", "companion.cli", "dut", "--serial", pty.dut_path,
             "--video", video], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_twin_without_video_still_answers_triggers(tmp_path: Path) -> None:
    with PtyPair() as pty:
        process = subprocess.Popen([sys.executable, "-m", "companion.cli", "dut",
                                    "--serial", pty.dut_path], stderr=subprocess.DEVNULL)
        try:
            with SerialLink.open(pty.pc_path, timeout=0) as link:
                wire = Wire(link, None)
                deadline = time.monotonic() + 20
                got = b""
                while b"t:1\n" not in got and time.monotonic() < deadline:
                    link.write(b"T111")           # retried until the twin is up, as the PC does
                    got += link.read(0.2)
                assert b"t:1\n" in got
                link.write(b"T000")
                assert wire.line() in (b"t:1\n", b"t:0\n")
        finally:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=10)
    assert process.returncode == 130


def test_twin_on_a_video_file_in_real_time(tmp_path: Path, frames) -> None:
    """`--video FILE`: the twin paces the file itself; the PC only answers and collects."""
    import cv2

    from companion.dut_link import DutLink

    clip = tmp_path / "flight.avi"
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (1280, 720))
    for _ in range(60):
        writer.write(cv2.cvtColor(frames[0], cv2.COLOR_GRAY2BGR))
    writer.release()
    with PtyPair() as pty:
        process = subprocess.Popen([sys.executable, "-m", "companion.cli", "dut",
                                    "--serial", pty.dut_path, "--video", str(clip)],
                                   stderr=subprocess.DEVNULL)
        try:
            with DutLink(SerialLink.open(pty.pc_path, timeout=0), _NoVideo()) as link:
                link.start(timeout_s=20.0)
                replies = []
                deadline = time.monotonic() + 10.0
                while time.monotonic() < deadline and not (
                        len(replies) >= 3 and any(r.yaw_rate_deg_s < -1.0 for r in replies)):
                    replies += link.poll(6.0, timeout_s=0.1)
                link.stop()
        finally:
            process.send_signal(signal.SIGINT)
            process.wait(timeout=10)
    assert len(replies) >= 3 and all(r.frame_id is None for r in replies)
    # The detector saw the pad in the file's frames. Not necessarily in the first reply: until
    # the PC's altitude answer arrives the controller holds (zero velocity, zero yaw rate).
    assert any(r.yaw_rate_deg_s < -1.0 for r in replies)
    assert link.bad_messages == 0


class _NoVideo:
    """The PC sends no frames: the twin has its own video source."""

    def send(self, frame: VideoFrame) -> None:
        raise AssertionError("no frame should be sent")

    def close(self) -> None:
        pass
