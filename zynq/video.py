"""The twin's video input: a local frame transport standing in for the board's HDMI port.

A :class:`VideoFrame` carries its id, its timestamp (the simulation or capture time the twin's
controller runs on; the twin never reads a clock) and a grey ``(H, W)`` or BGR ``(H, W, 3)`` uint8
image. Two delivery modes, chosen by the receiving side:

- ``FrameMode.EVERY`` (lockstep): every frame is delivered once, in order; a full queue pushes
  back on the sender instead of dropping.
- ``FrameMode.LATEST`` (real time): a newer frame replaces one not yet taken; the replaced frames
  are counted in ``dropped``.

Transports: :class:`LocalFrameChannel` within one process (thread-safe), and a Unix domain stream
socket across processes (:class:`UnixFrameReceiver` listens, as the board's HDMI input waits for a
source; :class:`UnixFrameSender` connects). For real-time demos :class:`CaptureFrameSource` reads a
video file or a camera through OpenCV. :func:`open_frame_source` builds a source from an address:
``unix:///path/to.sock``, a camera index (``0``) or device (``/dev/video0``), or a video file.

Wire format on the socket, per frame: a 25-byte little-endian header
``magic b"HLVF", frame_id u64, t_s f64, height u16, width u16, channels u8`` (channels 1 = grey,
3 = BGR), then ``height * width * channels`` bytes of the image in row-major order.
"""

from __future__ import annotations

import collections
import enum
import logging
import math
import os
import select
import socket
import stat
import struct
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from protocol.errors import HilLandingError

if TYPE_CHECKING:
    import cv2

logger = logging.getLogger(__name__)

HEADER = struct.Struct("<4sQdHHB")
MAGIC = b"HLVF"
UNIX_SCHEME = "unix://"
_RECV_CHUNK = 1 << 20


class VideoError(HilLandingError):
    """The video transport failed: no sender or receiver, a corrupt stream, an unusable source."""


class FrameMode(enum.Enum):
    EVERY = "every"
    LATEST = "latest"


@dataclass(frozen=True, slots=True)
class VideoFrame:
    frame_id: int
    t_s: float
    image: np.ndarray

    def __post_init__(self) -> None:
        image = self.image
        if image.dtype != np.uint8 or not (
            image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)
        ):
            raise ValueError(
                f"a frame is a grey (H, W) or BGR (H, W, 3) uint8 image, got "
                f"{image.dtype} {image.shape}"
            )
        if self.frame_id < 0:
            raise ValueError(f"frame_id must be >= 0, got {self.frame_id}")


class FrameSink(Protocol):
    def send(self, frame: VideoFrame) -> None: ...

    def close(self) -> None: ...


class FrameSource(Protocol):
    def receive(self, timeout_s: float = 0.0) -> VideoFrame | None:
        """The next frame (by this source's mode), waiting up to ``timeout_s``; None if none."""
        ...

    def fileno(self) -> int | None:
        """A descriptor that turns readable when a frame may be ready, or None (poll instead)."""
        ...

    def close(self) -> None: ...


class _FrameStore:
    """The mode's delivery rule, shared by every transport: a FIFO or a single slot."""

    def __init__(self, mode: FrameMode, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.mode = mode
        self.capacity = capacity if mode is FrameMode.EVERY else 1
        self.dropped = 0
        self._frames: collections.deque[VideoFrame] = collections.deque()

    @property
    def full(self) -> bool:
        return self.mode is FrameMode.EVERY and len(self._frames) >= self.capacity

    def put(self, frame: VideoFrame) -> None:
        if self.mode is FrameMode.LATEST and self._frames:
            self._frames.clear()
            self.dropped += 1
        self._frames.append(frame)

    def take(self) -> VideoFrame | None:
        return self._frames.popleft() if self._frames else None

    def __len__(self) -> int:
        return len(self._frames)


class LocalFrameChannel:
    """An in-process transport between threads: ``send`` on one side, ``receive`` on the other.

    In EVERY mode ``send`` waits while ``capacity`` frames are queued, up to ``send_timeout_s``,
    then raises :class:`VideoError` (a receiver that stopped must not hang the sender).
    """

    def __init__(self, mode: FrameMode = FrameMode.LATEST, capacity: int = 8,
                 send_timeout_s: float = 5.0) -> None:
        self._store = _FrameStore(mode, capacity)
        self._send_timeout_s = send_timeout_s
        self._cond = threading.Condition()
        self._closed = False

    @property
    def dropped(self) -> int:
        return self._store.dropped

    def send(self, frame: VideoFrame) -> None:
        with self._cond:
            if not self._cond.wait_for(lambda: self._closed or not self._store.full,
                                       self._send_timeout_s):
                raise VideoError(f"frame receiver took no frame for {self._send_timeout_s} s")
            if self._closed:
                raise VideoError("frame channel is closed")
            self._store.put(frame)
            self._cond.notify_all()

    def receive(self, timeout_s: float = 0.0) -> VideoFrame | None:
        with self._cond:
            self._cond.wait_for(lambda: self._closed or len(self._store) > 0, timeout_s)
            frame = self._store.take()
            self._cond.notify_all()
            return frame

    def fileno(self) -> int | None:
        return None

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()


def frame_header(frame: VideoFrame) -> bytes:
    """The header that precedes the frame's pixels on the socket."""
    channels = 1 if frame.image.ndim == 2 else 3
    height, width = frame.image.shape[:2]
    return HEADER.pack(MAGIC, frame.frame_id, frame.t_s, height, width, channels)


def encode_frame(frame: VideoFrame) -> bytes:
    """The frame as it travels on the socket: header then raw pixels."""
    return frame_header(frame) + np.ascontiguousarray(frame.image).tobytes()


class FrameStreamDecoder:
    """Incremental decoder of the socket's byte stream: fed chunks, hands back whole frames.

    Chunks are kept as they come and joined once per header or image, so a frame's pixels are
    copied once, however many reads brought them.
    """

    def __init__(self) -> None:
        self._chunks: list[bytes] = []
        self._size = 0
        self._header: tuple[int, float, tuple[int, ...]] | None = None  # of the frame being read

    def feed(self, data: bytes) -> list[VideoFrame]:
        if data:
            self._chunks.append(bytes(data))
            self._size += len(data)
        frames = []
        while True:
            if self._header is None:
                if self._size < HEADER.size:
                    break
                raw = self._take(HEADER.size)
                magic, frame_id, t_s, height, width, channels = HEADER.unpack(raw)
                if magic != MAGIC or channels not in (1, 3):
                    raise VideoError(f"corrupt video stream (header {raw[:8]!r})")
                self._header = (frame_id, t_s,
                                (height, width) if channels == 1 else (height, width, 3))
            frame_id, t_s, shape = self._header
            if self._size < math.prod(shape):
                break
            pixels = np.frombuffer(self._take(math.prod(shape)), dtype=np.uint8)
            frames.append(VideoFrame(frame_id, t_s, pixels.reshape(shape)))
            self._header = None
        return frames

    def _take(self, count: int) -> bytes:
        joined = self._chunks[0] if len(self._chunks) == 1 else b"".join(self._chunks)
        rest = joined[count:]
        self._chunks = [rest] if rest else []
        self._size = len(rest)
        return joined[:count] if rest else joined


def unix_socket_path(address: str) -> str:
    """The filesystem path of a ``unix:///path`` address."""
    if not address.startswith(UNIX_SCHEME) or len(address) == len(UNIX_SCHEME):
        raise ValueError(f"not a unix socket address (unix:///path/to.sock): {address!r}")
    return address[len(UNIX_SCHEME):]


class UnixFrameReceiver:
    """The receiving end of the cross-process transport: listens on a Unix socket path.

    One sender at a time; when it disconnects the next one is accepted. Frames are read off the
    socket whenever :meth:`receive` or :meth:`poll` runs, so call them from the twin's loop (its
    ``select`` on :meth:`fileno` says when). In EVERY mode reading pauses while ``capacity``
    frames wait, which pushes back on the sender instead of dropping.
    """

    def __init__(self, path: str, mode: FrameMode = FrameMode.LATEST, capacity: int = 8) -> None:
        self.path = path
        self._store = _FrameStore(mode, capacity)
        self._listener: socket.socket | None = None
        self._conn: socket.socket | None = None
        self._decoder = FrameStreamDecoder()

    def __enter__(self) -> UnixFrameReceiver:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def dropped(self) -> int:
        return self._store.dropped

    def open(self) -> None:
        """Bind and listen on ``path`` (a stale socket file left by a dead twin is replaced).

        Nothing if already listening (so ``with open_frame_source(...)`` opens once)."""
        if self._listener is not None:
            return
        if os.path.exists(self.path):
            if not _is_socket(self.path):
                raise VideoError(f"{self.path} exists and is not a socket")
            os.unlink(self.path)
        listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            listener.bind(self.path)
        except OSError as exc:
            listener.close()
            raise VideoError(f"cannot listen on {self.path}: {exc.strerror}") from exc
        listener.listen(1)
        listener.setblocking(False)
        self._listener = listener
        logger.info("video: listening on %s (%s)", self.path, self._store.mode.value)

    def fileno(self) -> int | None:
        if self._conn is not None:
            return self._conn.fileno()
        return self._listener.fileno() if self._listener is not None else None

    def poll(self) -> None:
        """Accept a waiting sender and read whatever it has sent, without blocking."""
        if self._listener is None:
            raise VideoError("frame receiver is not open")
        if self._conn is None:
            try:
                conn, _ = self._listener.accept()
            except BlockingIOError:
                return
            conn.setblocking(False)
            self._conn = conn
            self._decoder = FrameStreamDecoder()
            logger.info("video: sender connected on %s", self.path)
        while not self._store.full:
            try:
                data = self._conn.recv(_RECV_CHUNK)
            except BlockingIOError:
                return
            if not data:
                self._drop_sender("sender disconnected")
                return
            try:
                frames = self._decoder.feed(data)
            except VideoError as exc:
                self._drop_sender(str(exc))
                return
            for frame in frames:
                self._store.put(frame)

    def receive(self, timeout_s: float = 0.0) -> VideoFrame | None:
        deadline = time.monotonic() + timeout_s
        while True:
            self.poll()
            # In LATEST mode a frame read now may still be superseded by bytes already queued,
            # which poll() drains first; so the frame returned is the newest one fully received.
            frame = self._store.take()
            remaining = deadline - time.monotonic()
            if frame is not None or remaining <= 0:
                return frame
            select.select([self.fileno()], [], [], remaining)

    def _drop_sender(self, why: str) -> None:
        logger.info("video: %s on %s", why, self.path)
        if self._conn is not None:
            self._conn.close()
        self._conn = None

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._listener is not None:
            self._listener.close()
            self._listener = None
            if _is_socket(self.path):
                os.unlink(self.path)


class UnixFrameSender:
    """The sending end of the cross-process transport (the PC's HDMI output to the twin)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._sock: socket.socket | None = None

    def __enter__(self) -> UnixFrameSender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def connect(self, timeout_s: float = 5.0) -> None:
        """Connect, retrying until the receiver listens or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while True:
            sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                sock.connect(self.path)
            except (FileNotFoundError, ConnectionRefusedError) as exc:
                sock.close()
                if time.monotonic() >= deadline:
                    raise VideoError(
                        f"no frame receiver on {self.path} after {timeout_s} s"
                    ) from exc
                time.sleep(0.02)
                continue
            self._sock = sock
            return

    def send(self, frame: VideoFrame) -> None:
        if self._sock is None:
            raise VideoError(f"frame sender for {self.path} is not connected")
        try:
            # Header and pixels separately: the image goes out without an extra copy.
            self._sock.sendall(frame_header(frame))
            self._sock.sendall(memoryview(np.ascontiguousarray(frame.image)).cast("B"))
        except OSError as exc:
            raise VideoError(f"frame receiver on {self.path} is gone: {exc}") from exc

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class CaptureFrameSource:
    """Frames from a video file or a camera through OpenCV, for real-time demos (latest wins).

    A reader thread keeps only the newest frame; a file is paced at its own frame rate and ends
    at its last frame. Timestamps are the capture's position for a file, the monotonic clock at
    capture for a camera.
    """

    def __init__(self, target: str | int) -> None:
        self.target = target
        self._channel = LocalFrameChannel(FrameMode.LATEST)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> CaptureFrameSource:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def dropped(self) -> int:
        return self._channel.dropped

    def open(self) -> None:
        """Start capturing; nothing if already started."""
        import cv2

        if self._thread is not None:
            return

        # OpenCV logs its own lines on a failed open; the error below says it in one.
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
        try:
            capture = cv2.VideoCapture(self.target)
        finally:
            cv2.utils.logging.setLogLevel(level)
        if not capture.isOpened():
            raise VideoError(f"cannot open video source {self.target!r}")
        self._thread = threading.Thread(target=self._run, args=(capture,),
                                        name="video-capture", daemon=True)
        self._thread.start()

    def _run(self, capture: cv2.VideoCapture) -> None:
        import cv2

        is_file = isinstance(self.target, str) and not self.target.startswith("/dev/")
        period_s = 1.0 / (capture.get(cv2.CAP_PROP_FPS) or 30.0)
        frame_id = 0
        next_due = time.monotonic()
        try:
            while not self._stop.is_set():
                ok, image = capture.read()
                if not ok:
                    logger.info("video: %r has no more frames", self.target)
                    return
                if is_file:
                    t_s = capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
                    next_due += period_s
                    self._stop.wait(max(0.0, next_due - time.monotonic()))
                else:
                    t_s = time.monotonic()
                try:
                    self._channel.send(VideoFrame(frame_id, t_s, image))
                except VideoError:  # closed while this frame was in flight
                    return
                frame_id += 1
        finally:
            capture.release()

    def receive(self, timeout_s: float = 0.0) -> VideoFrame | None:
        return self._channel.receive(timeout_s)

    def fileno(self) -> int | None:
        return None

    def close(self) -> None:
        self._stop.set()
        self._channel.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None


def open_frame_source(address: str, mode: FrameMode = FrameMode.LATEST
                      ) -> UnixFrameReceiver | CaptureFrameSource:
    """A source for ``address``: ``unix:///path``, a camera index or device, or a video file.

    The source is opened (listening, or capturing) before it is returned. OpenCV sources run in
    real time only (latest frame wins), whatever ``mode`` says.
    """
    if address.startswith(UNIX_SCHEME):
        source: UnixFrameReceiver | CaptureFrameSource = UnixFrameReceiver(
            unix_socket_path(address), mode)
    elif address.isdigit():
        source = CaptureFrameSource(int(address))
    elif address.startswith("/dev/") or os.path.isfile(address):
        source = CaptureFrameSource(address)
    else:
        raise ValueError(
            f"video source {address!r} is neither unix:///path, a camera index or device, "
            "nor an existing video file"
        )
    if isinstance(source, CaptureFrameSource) and mode is FrameMode.EVERY:
        logger.warning("video: %r runs in real time only; every-frame mode ignored", address)
    source.open()
    return source


def _is_socket(path: str) -> bool:
    try:
        return stat.S_ISSOCK(os.stat(path).st_mode)
    except FileNotFoundError:
        return False
