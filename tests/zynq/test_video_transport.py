"""The twin's frame transport: in-process channel, Unix socket across processes, OpenCV sources."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from zynq.video import (
    FrameMode,
    FrameStreamDecoder,
    LocalFrameChannel,
    UnixFrameReceiver,
    UnixFrameSender,
    VideoError,
    VideoFrame,
    encode_frame,
    open_frame_source,
)


def _frame(frame_id: int, rng: np.random.Generator, shape: tuple[int, ...] = (18, 32)
           ) -> VideoFrame:
    return VideoFrame(frame_id, frame_id * 0.02, rng.integers(0, 256, shape, dtype=np.uint8))


def _same(a: VideoFrame, b: VideoFrame) -> bool:
    return (a.frame_id, a.t_s) == (b.frame_id, b.t_s) and np.array_equal(a.image, b.image)


def test_frame_rejects_bad_images() -> None:
    with pytest.raises(ValueError, match="uint8"):
        VideoFrame(0, 0.0, np.zeros((4, 4), dtype=np.float32))
    with pytest.raises(ValueError, match="BGR"):
        VideoFrame(0, 0.0, np.zeros((4, 4, 4), dtype=np.uint8))


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), cuts=st.lists(st.integers(0, 4000), max_size=8))
def test_stream_decoder_returns_the_frames_for_any_chunking(seed: int, cuts: list[int]) -> None:
    rng = np.random.default_rng(seed)
    frames = [_frame(0, rng), _frame(1, rng, (10, 12, 3)), _frame(7, rng, (1, 1))]
    stream = b"".join(encode_frame(f) for f in frames)
    bounds = sorted({min(c, len(stream)) for c in cuts} | {0, len(stream)})
    decoder = FrameStreamDecoder()
    decoded = [f for lo, hi in zip(bounds, bounds[1:]) for f in decoder.feed(stream[lo:hi])]
    assert len(decoded) == len(frames)
    assert all(_same(a, b) for a, b in zip(decoded, frames))


def test_stream_decoder_rejects_a_corrupt_stream() -> None:
    with pytest.raises(VideoError, match="corrupt"):
        FrameStreamDecoder().feed(b"JUNK" + bytes(40))


def test_local_channel_every_mode_delivers_each_frame_in_order() -> None:
    rng = np.random.default_rng(1)
    channel = LocalFrameChannel(FrameMode.EVERY, capacity=4)
    frames = [_frame(i, rng) for i in range(4)]
    for f in frames:
        channel.send(f)
    got = [channel.receive() for _ in range(4)]
    assert all(_same(a, b) for a, b in zip(got, frames))
    assert channel.receive() is None
    assert channel.dropped == 0


def test_local_channel_latest_mode_keeps_only_the_newest() -> None:
    rng = np.random.default_rng(2)
    channel = LocalFrameChannel(FrameMode.LATEST)
    for i in range(5):
        channel.send(_frame(i, rng))
    assert channel.receive().frame_id == 4
    assert channel.receive() is None
    assert channel.dropped == 4


def test_local_channel_full_queue_times_out_instead_of_hanging() -> None:
    rng = np.random.default_rng(3)
    channel = LocalFrameChannel(FrameMode.EVERY, capacity=1, send_timeout_s=0.05)
    channel.send(_frame(0, rng))
    with pytest.raises(VideoError, match="took no frame"):
        channel.send(_frame(1, rng))


def test_local_channel_hands_frames_across_threads() -> None:
    rng = np.random.default_rng(4)
    channel = LocalFrameChannel(FrameMode.EVERY, capacity=2)
    frames = [_frame(i, rng) for i in range(20)]
    sender = threading.Thread(target=lambda: [channel.send(f) for f in frames])
    sender.start()
    got = [channel.receive(timeout_s=2.0) for _ in frames]
    sender.join()
    assert [f.frame_id for f in got] == list(range(20))


SENDER_SCRIPT = """
import sys, numpy as np
from zynq.video import UnixFrameSender, VideoFrame
rng = np.random.default_rng(int(sys.argv[2]))
with UnixFrameSender(sys.argv[1]) as tx:
    tx.connect(timeout_s=10.0)
    for i in range(int(sys.argv[3])):
        tx.send(VideoFrame(i, i * 0.5, rng.integers(0, 256, (720, 1280), dtype=np.uint8)))
"""


def test_unix_socket_every_mode_across_processes(tmp_path: Path) -> None:
    """A sender process pushes 720p frames faster than they are taken; none is lost."""
    path = str(tmp_path / "video.sock")
    with UnixFrameReceiver(path, FrameMode.EVERY, capacity=2) as rx:
        proc = subprocess.Popen([sys.executable, "-c", SENDER_SCRIPT, path, "11", "12"])
        try:
            got = [rx.receive(timeout_s=20.0) for _ in range(12)]
        finally:
            proc.wait(timeout=20)
    assert proc.returncode == 0
    rng = np.random.default_rng(11)
    expected = [VideoFrame(i, i * 0.5, rng.integers(0, 256, (720, 1280), dtype=np.uint8))
                for i in range(12)]
    assert all(_same(a, b) for a, b in zip(got, expected))
    assert rx.dropped == 0


def test_unix_socket_latest_mode_and_a_second_sender(tmp_path: Path) -> None:
    path = str(tmp_path / "video.sock")
    rng = np.random.default_rng(5)
    with UnixFrameReceiver(path, FrameMode.LATEST) as rx:
        with UnixFrameSender(path) as tx:
            tx.connect()
            for i in range(5):
                tx.send(_frame(i, rng, (8, 8, 3)))
        # The sender has closed: everything it sent is readable, only the newest is handed out.
        newest = rx.receive(timeout_s=2.0)
        assert newest.frame_id == 4 and newest.image.shape == (8, 8, 3)
        assert rx.dropped == 4
        with UnixFrameSender(path) as tx2:
            tx2.connect()
            tx2.send(_frame(9, rng))
            assert rx.receive(timeout_s=2.0).frame_id == 9
    assert not Path(path).exists()


def test_unix_receiver_replaces_a_stale_socket_but_not_a_file(tmp_path: Path) -> None:
    path = tmp_path / "video.sock"
    stale = UnixFrameReceiver(str(path))
    stale.open()
    stale._listener.close()  # a twin that died without cleaning up leaves the socket file
    stale._listener = None
    assert path.exists()
    with UnixFrameReceiver(str(path)) as rx:
        assert rx.fileno() is not None
    plain = tmp_path / "plain"
    plain.write_text("not a socket")
    with pytest.raises(VideoError, match="not a socket"):
        UnixFrameReceiver(str(plain)).open()


def test_sender_without_receiver_times_out(tmp_path: Path) -> None:
    with pytest.raises(VideoError, match="no frame receiver"):
        UnixFrameSender(str(tmp_path / "nobody.sock")).connect(timeout_s=0.1)


def test_sender_to_a_vanished_receiver_fails_clearly(tmp_path: Path) -> None:
    path = str(tmp_path / "video.sock")
    rng = np.random.default_rng(6)
    with UnixFrameReceiver(path) as rx, UnixFrameSender(path) as tx:
        tx.connect()
        rx.poll()
        rx.close()
        with pytest.raises(VideoError, match="gone"):
            for i in range(50):  # the first writes may still land in the socket buffer
                tx.send(_frame(i, rng, (720, 1280)))


def test_video_file_source_reads_frames_in_order(tmp_path: Path) -> None:
    """A file plays at its own rate (20 frames at 20 fps here), newest frame first."""
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (64, 48))
    for i in range(20):
        writer.write(np.full((48, 64, 3), 10 * i, dtype=np.uint8))
    writer.release()
    seen = []
    with open_frame_source(str(path)) as source:
        while (frame := source.receive(timeout_s=1.0)) is not None:
            seen.append(frame)
    ids = [f.frame_id for f in seen]
    assert len(ids) >= 5 and ids == sorted(set(ids)) and ids[-1] == 19
    assert seen[0].image.shape == (48, 64, 3)
    # Timestamps come from the file (50 ms apart), brightness follows the index (JPEG: roughly).
    assert all(abs(f.t_s - 0.05 * f.frame_id) < 0.01 for f in seen)
    assert all(abs(float(f.image.mean()) - 10 * f.frame_id) < 8 for f in seen)


def test_open_frame_source_rejects_unknown_addresses(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="neither"):
        open_frame_source(str(tmp_path / "missing.mp4"))
    with pytest.raises(ValueError, match="unix"):
        open_frame_source("unix://")


def test_wire_header_is_as_documented() -> None:
    """25 bytes: magic, frame id u64, t_s f64, height u16, width u16, channels u8 (little-endian)."""
    import struct

    data = encode_frame(VideoFrame(258, 1.5, np.zeros((3, 2, 3), dtype=np.uint8)))
    assert len(data) == 25 + 18
    assert data[:25] == b"HLVF" + struct.pack("<Q", 258) + struct.pack("<d", 1.5) \
        + bytes([3, 0, 2, 0, 3])


def test_opening_twice_listens_once(tmp_path: Path) -> None:
    """open_frame_source opens; a `with` on its result must not open a second listener."""
    path = str(tmp_path / "video.sock")
    with open_frame_source(f"unix://{path}", FrameMode.EVERY) as rx:
        first = rx.fileno()
        rx.open()
        assert rx.fileno() == first
        with UnixFrameSender(path) as tx:
            tx.connect()
            tx.send(_frame(0, np.random.default_rng(8)))
            assert rx.receive(timeout_s=2.0).frame_id == 0
