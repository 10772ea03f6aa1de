"""The companion's DUT link against the in-process twin, the twin process over a pty, and faults."""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from companion.dut_link import (
    DutLink,
    DutLinkError,
    DutReplyLostError,
    DutTimeoutError,
    InProcessTwin,
    TwinProcess,
    open_in_process_twin,
    open_serial_dut,
)
from protocol.serial_link import PtyPair
from sitl.camera import Camera, CameraParams
from sitl.marker import expected_sizes_px
from sitl.pose import Pose
from sitl.world import World
from zynq.firmware import Firmware, default_firmware
from zynq.measurement import PadMeasurement
from zynq.video import FrameMode, LocalFrameChannel, VideoFrame

ALTITUDE_M = 6.0


@pytest.fixture(scope="module")
def images() -> list[np.ndarray]:
    """The pad in view from a few poses around it, as the simulated camera renders it."""
    camera = Camera(CameraParams(), World(seed=5))
    poses = [Pose.from_cli(-0.6, -0.8, ALTITUDE_M, 15.0), Pose.from_cli(0.4, 0.3, ALTITUDE_M, -30.0),
             Pose.from_cli(0.0, 0.0, ALTITUDE_M, 0.0)]
    return [camera.render_gray(pose) for pose in poses]


def fly(link: DutLink, images: list[np.ndarray], repeats: int = 2) -> list[tuple]:
    link.start()
    replies = [link.exchange(image, 0.1 * i, ALTITUDE_M)
               for i, image in enumerate(images * repeats)]
    link.stop()
    return [(r.frame_id, r.land, r.vx_m_s, r.vy_m_s, r.vz_m_s, r.yaw_rate_deg_s) for r in replies]


def test_lockstep_with_the_in_process_twin_is_deterministic(images) -> None:
    first, second = open_in_process_twin(), open_in_process_twin()
    a, b = fly(first, images), fly(second, images)
    assert a == b
    assert [r[0] for r in a] == list(range(len(images) * 2))
    assert not any(r[1] for r in a)
    assert a[0][5] < -1.0                    # yawed clockwise of the pad: turn back
    assert first.bad_messages == 0 and not first.running


def test_figures_answer_the_altitude(images) -> None:
    """The twin's detector gets the sizes for the altitude the link sent."""
    seen = []

    class Spy:
        def measure(self, frame, ring_px, square_px):
            seen.append((ring_px, square_px))
            return None

    from zynq.controller import LandingController

    twin = InProcessTwin(Firmware(Spy(), LandingController(), FrameMode.EVERY))
    link = DutLink(twin, twin)
    link.start()
    for altitude in (9.87, 3.0):
        link.exchange(images[0], 0.0, altitude)
    assert seen == [expected_sizes_px(9.87), expected_sizes_px(3.0)]


@dataclass
class Command:
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    vz_m_s: float = 0.0
    yaw_rate_deg_s: float = 0.0
    land: bool = False


class LandBelow:
    """A controller that lands under 1 m (the real one needs a whole descent to get there)."""

    def reset(self) -> None:
        pass

    def update(self, measurement, altitude_m, t_s) -> Command:
        return Command(vz_m_s=0.5, land=altitude_m < 1.0)


class NoPad:
    def measure(self, frame, ring_px, square_px) -> PadMeasurement | None:
        return None


def test_land_reply_ends_the_run(images) -> None:
    twin = InProcessTwin(Firmware(NoPad(), LandBelow(), FrameMode.EVERY))
    link = DutLink(twin, twin)
    link.start()
    assert link.exchange(images[0], 0.0, 2.0).vz_m_s == 0.5
    reply = link.exchange(images[0], 0.1, 0.8)
    assert reply.land and reply.frame_id == 1 and reply.latency_s >= 0
    assert not link.running
    with pytest.raises(DutLinkError, match="not started"):
        link.exchange(images[0], 0.2, 0.8)


class Lossy:
    """A byte link that loses the first ``drop`` writes (a DUT still booting) and injects noise
    at the start of every line it delivers (garbage between messages)."""

    def __init__(self, inner: InProcessTwin, drop: int, noise: bytes,
                 rng: np.random.Generator) -> None:
        self.inner, self.drop, self.noise, self.rng = inner, drop, noise, rng
        self.injected = 0

    def write(self, data: bytes) -> None:
        if self.drop > 0:
            self.drop -= 1
            return
        self.inner.write(data)

    def read(self, timeout: float) -> bytes:
        out = b""
        for line in self.inner.read(timeout).splitlines(keepends=True):
            junk = self.noise[: int(self.rng.integers(0, len(self.noise) + 1))]
            self.injected += len(junk)
            out += junk + line
        return out

    def close(self) -> None:
        pass


def test_trigger_retries_and_noise_is_counted(images) -> None:
    twin = InProcessTwin(default_firmware(FrameMode.EVERY))
    lossy = Lossy(twin, drop=2, noise=b"\x00\xfe#%?", rng=np.random.default_rng(7))
    link = DutLink(lossy, twin, retry_s=0.05)
    link.start(timeout_s=2.0)                 # T000 sent three times, the third one heard
    noisy = [link.exchange(image, 0.1 * i, ALTITUDE_M) for i, image in enumerate(images)]
    clean = fly(open_in_process_twin(), images, repeats=1)
    assert [(r.frame_id, r.vx_m_s, r.vy_m_s, r.yaw_rate_deg_s) for r in noisy] == \
        [(c[0], c[2], c[3], c[5]) for c in clean]
    assert lossy.injected > 0 and link.bad_messages == lossy.injected


def test_unanswered_trigger_times_out() -> None:
    twin = InProcessTwin(default_firmware(FrameMode.EVERY))
    link = DutLink(Lossy(twin, drop=10**6, noise=b"", rng=np.random.default_rng(0)), twin,
                   retry_s=0.05)
    started = time.monotonic()
    with pytest.raises(DutTimeoutError, match="T000 with t:0") as caught:
        link.start(timeout_s=0.3)          # start() stops the DUT first: that is what fails
    assert 0.3 <= time.monotonic() - started < 5.0  # bounded: it gave up, it did not hang
    assert caught.value.waiting_for == "t:0"


def test_serial_port_with_nobody_behind_it_times_out() -> None:
    """A real pty with no DUT on the other end: a clear timeout, not a hang."""
    with PtyPair() as pty:
        link = open_serial_dut(pty.pc_path, LocalFrameChannel(), retry_s=0.05)
        with link, pytest.raises(DutTimeoutError, match="within 0.3 s"):
            link.start(timeout_s=0.3)


def test_real_time_push_with_the_in_process_twin(images) -> None:
    twin = InProcessTwin(default_firmware(FrameMode.LATEST))
    link = DutLink(twin, twin)
    link.start()
    replies = []
    for i in range(6):
        replies += link.push(images[i % len(images)], 0.05 * i, ALTITUDE_M)
    # The synchronous twin answers each frame within the same push.
    assert [r.frame_id for r in replies] == list(range(6))
    assert link.bad_messages == 0


class LateVideo:
    """A video line whose frames reach the twin only when released: in real time the PC may
    send frame N+1 before the DUT has even asked for frame N."""

    def __init__(self, twin: InProcessTwin) -> None:
        self.twin = twin
        self.held: list[VideoFrame] = []

    def send(self, frame: VideoFrame) -> None:
        self.held.append(frame)

    def release_oldest(self) -> None:
        self.twin.send(self.held.pop(0))

    def close(self) -> None:
        pass


def test_real_time_replies_name_a_frame_of_ours_when_frames_overtake_requests(images) -> None:
    """Frame 1 goes out before the DUT asks for frame 0: the a: for frame 1 then finds no frame
    waiting, and must still be credited to our newest frame, not to a video of the DUT's own."""
    twin = InProcessTwin(default_firmware(FrameMode.LATEST))
    video = LateVideo(twin)
    link = DutLink(twin, video)
    link.start()
    replies = link.push(images[0], 0.0, ALTITUDE_M) + link.push(images[1], 0.04, ALTITUDE_M)
    for _ in range(2):
        video.release_oldest()
        replies += link.poll(ALTITUDE_M)  # the twin's a: is answered ...
        replies += link.poll(ALTITUDE_M)  # ... and its v: and y: come back
    ids = [r.frame_id for r in replies]
    assert len(replies) == 2 and None not in ids
    assert ids == sorted(ids) and ids[-1] == 1
    assert link.bad_messages == 0


@pytest.fixture(scope="module")
def twin_process():
    with TwinProcess(lockstep=True, timeout_s=5.0) as twin:
        yield twin


def test_lockstep_over_a_pty_matches_the_in_process_twin(twin_process, images) -> None:
    link = twin_process.link
    over_pty = fly(link, images)
    in_process = fly(open_in_process_twin(), images)
    assert over_pty == in_process
    assert link.bad_messages == 0
    link.start()
    assert 0 < link.exchange(images[0], 0.0, ALTITUDE_M).latency_s < 5.0
    link.stop()


def test_noise_on_the_pty_both_ways_is_skipped_and_counted(twin_process, images) -> None:
    link = twin_process.link
    link.start()
    noise = b"\x00\xff#AmC~T1\r\n"  # frame letters too: the twin's decoder must resync
    before = link.bad_messages
    replies = []
    for i, image in enumerate(images * 2):
        twin_process.inject(noise, toward_pc=True)
        twin_process.inject(noise, toward_pc=False)
        reply = link.exchange(image, 0.1 * i, ALTITUDE_M)
        replies.append((reply.vx_m_s, reply.vy_m_s, reply.vz_m_s, reply.yaw_rate_deg_s))
    link.stop()
    clean = fly(open_in_process_twin(), images)
    assert replies == [c[2:] for c in clean]
    assert link.bad_messages - before == len(noise) * len(replies)


def test_real_time_over_a_pty_returns_replies_for_pushed_frames(images) -> None:
    with TwinProcess(lockstep=False) as twin:
        link = twin.link
        link.start(timeout_s=10.0)
        replies, sent = [], 0
        deadline = time.monotonic() + 10.0
        while len(replies) < 3 and time.monotonic() < deadline:
            replies += link.push(images[sent % len(images)], 0.03 * sent, ALTITUDE_M)
            sent += 1
            replies += link.poll(ALTITUDE_M, timeout_s=0.03)
        link.stop()
    assert len(replies) >= 3
    ids = [r.frame_id for r in replies]
    # Non-decreasing, not strictly: an a: that comes after a newer frame took the place of the
    # one it was for is credited to that newer frame, and so may the next a:.
    assert None not in ids and ids == sorted(ids) and ids[-1] < sent
    assert all(0 < r.latency_s < 5.0 for r in replies)


def test_a_killed_twin_process_gives_a_timeout(images) -> None:
    with TwinProcess(lockstep=True, timeout_s=0.5) as twin:
        link = twin.link
        link.start(timeout_s=10.0)
        link.exchange(images[0], 0.0, ALTITUDE_M, timeout_s=10.0)
        twin.kill()
        started = time.monotonic()
        with pytest.raises(DutTimeoutError, match="no reply to frame 1 within 0.5 s"):
            link.exchange(images[1], 0.1, ALTITUDE_M)
        assert time.monotonic() - started < 8.0  # bounded: no hang


def test_frames_sent_to_the_twin_can_be_recorded(images, tmp_path) -> None:
    from companion.video import VideoRecorder

    recorder = VideoRecorder(tmp_path / "landing.avi", fps=10.0)
    with open_in_process_twin(video_sinks=[recorder]) as link:
        fly(link, images)
    assert recorder.frames_written == len(images) * 2
    capture = cv2.VideoCapture(str(tmp_path / "landing.avi"))
    assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == len(images) * 2
    ok, first = capture.read()
    capture.release()
    assert ok and first.shape == images[0].shape + (3,)


def test_start_recovers_a_dut_left_waiting_by_an_earlier_session(images) -> None:
    """A session died after the DUT asked a:; the next one must still get replies."""
    twin = InProcessTwin(default_firmware(FrameMode.EVERY))
    crashed = DutLink(twin, twin)
    crashed.start()
    twin.send(VideoFrame(99, 0.0, images[0]))    # the DUT asks a:, and nobody answers it
    assert twin.read(0.0) == b"a:\n"
    fresh = DutLink(twin, twin)
    fresh.start()
    reply = fresh.exchange(images[1], 1.0, ALTITUDE_M)
    assert reply.frame_id == 0 and not reply.land


def test_altitude_must_be_a_number(images) -> None:
    link = open_in_process_twin()
    link.start()
    with pytest.raises(ValueError, match="finite"):
        link.exchange(images[0], 0.0, float("nan"))


class Garble:
    """Garbles chosen lines or frames on their way (a bit error on a real line)."""

    def __init__(self, inner: InProcessTwin, line: bytes = b"", write: bytes = b"") -> None:
        self.inner, self.line, self.write_target = inner, line, write

    def write(self, data: bytes) -> None:
        if self.write_target and data.startswith(self.write_target):
            self.write_target = b""                  # once
            data = b"#" + data[1:]
        self.inner.write(data)

    def read(self, timeout: float) -> bytes:
        data = self.inner.read(timeout)
        if self.line and self.line in data:
            data = data.replace(self.line, b"#" + self.line[1:], 1)
            self.line = b""                           # once
        return data

    def close(self) -> None:
        pass


@pytest.mark.parametrize("line", [b"a:\n", b"f:\n"])
def test_a_garbled_request_is_recovered_by_resending_the_answers(images, line: bytes) -> None:
    twin = InProcessTwin(default_firmware(FrameMode.EVERY))
    link = DutLink(Garble(twin, line=line), twin, retry_s=0.05)
    link.start()
    reply = link.exchange(images[0], 0.0, ALTITUDE_M)
    assert reply.frame_id == 0 and link.nudges == 1 and link.bad_messages > 0
    assert link.exchange(images[1], 0.1, ALTITUDE_M).frame_id == 1


@pytest.mark.parametrize("line", [b"v:", b"y:"])
def test_a_garbled_reply_is_reported_and_the_next_frame_works(images, line: bytes) -> None:
    twin = InProcessTwin(default_firmware(FrameMode.EVERY))
    link = DutLink(Garble(twin, line=line), twin, retry_s=0.05, timeout_s=5.0)
    link.start()
    started = time.monotonic()
    with pytest.raises(DutReplyLostError, match="frame 0 was garbled") as caught:
        link.exchange(images[0], 0.0, ALTITUDE_M)
    assert caught.value.frame_id == 0
    assert time.monotonic() - started < 4.0  # well before the 5 s timeout
    assert link.exchange(images[1], 0.1, ALTITUDE_M).frame_id == 1


def test_a_garbled_answer_is_resent_after_retry_s_not_after_the_timeout(images) -> None:
    """Our altitude answer is garbled on its way: the DUT waits for one that never comes, and
    owes us frame 0's reply; retry_s of silence is enough to resend the answers."""
    twin = InProcessTwin(default_firmware(FrameMode.EVERY))
    link = DutLink(Garble(twin, write=b"Am"), twin, retry_s=0.05, timeout_s=5.0)
    link.start()
    started = time.monotonic()
    assert link.exchange(images[0], 0.0, ALTITUDE_M).frame_id == 0
    assert time.monotonic() - started < 1.0 and link.nudges == 1
    assert link.exchange(images[1], 0.1, ALTITUDE_M).frame_id == 1


def test_real_time_resends_a_lost_answer_though_frames_keep_coming(images) -> None:
    """Real time sends a frame every cycle; the DUT's silence since it last spoke still counts,
    so a lost answer is resent after retry_s, not after timeout_s."""
    twin = InProcessTwin(default_firmware(FrameMode.LATEST))
    link = DutLink(Garble(twin, write=b"Am"), twin, retry_s=0.1, timeout_s=5.0)
    link.start()
    replies = []
    started = time.monotonic()
    while not replies and time.monotonic() - started < 5.0:
        replies += link.push(images[0], 0.0, ALTITUDE_M)    # a frame every 20 ms
        replies += link.poll(ALTITUDE_M, timeout_s=0.02)
    assert replies and time.monotonic() - started < 1.0, link.nudges
    assert link.nudges == 1


def test_real_time_resyncs_after_a_garbled_answer(images) -> None:
    """In real time nothing times out: a DUT silent for timeout_s gets the answers resent."""
    twin = InProcessTwin(default_firmware(FrameMode.LATEST))
    link = DutLink(Garble(twin, write=b"Am"), twin, retry_s=0.05, timeout_s=0.2)
    link.start()
    replies = []
    deadline = time.monotonic() + 5.0
    while len(replies) < 3 and time.monotonic() < deadline:
        replies += link.push(images[0], 0.0, ALTITUDE_M)
        replies += link.poll(ALTITUDE_M, timeout_s=0.02)
    assert len(replies) >= 3 and link.nudges >= 1


def test_a_twin_with_a_cold_numba_cache_answers_its_first_frame_in_time(
        images, tmp_path, monkeypatch) -> None:
    """A fresh install has no compiled numba code: the twin compiles before it opens its port,
    so the first frame is answered within the link's default timeout, not after the compile."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba-cache"))  # the child's cache
    with TwinProcess(lockstep=True) as twin:
        link = twin.link
        link.start(timeout_s=10.0)
        reply = link.exchange(images[0], 0.0, ALTITUDE_M)  # the default 2 s timeout
        link.stop()
    assert reply.frame_id == 0
    assert any((tmp_path / "numba-cache").rglob("*.nbi"))  # it did compile afresh


def test_an_in_process_twin_with_a_cold_numba_cache_answers_its_first_frame_in_time(
        fresh_python, tmp_path) -> None:
    """The in-process twin runs the firmware inside exchange(), so a compile on the first frame
    would count against the reply timeout (and a campaign's first trial would lose a frame)."""
    result = fresh_python("""
        import numpy as np
        from companion.dut_link import open_in_process_twin

        link = open_in_process_twin()
        link.start()
        reply = link.exchange(np.full((720, 1280), 128, np.uint8), 0.0, 5.0)  # default timeout
        print(reply.frame_id, link.unexpected)
    """, env={"NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")})
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["0", "0"]
    assert any((tmp_path / "numba-cache").rglob("*.nbi"))  # it did compile afresh
