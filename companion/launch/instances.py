"""Instance numbers for SITLs that run side by side (one per campaign worker).

Each launcher holds an exclusive ``flock`` on ``<tmp>/hil-landing-launch/<kind>-<n>.lock`` while
its SITL may run, so parallel workers, campaigns and test runs on one machine never pick the
same instance (and so the same ports). The lock dies with the process that held it: no stale
locks after a crash.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

from companion.launch.errors import LaunchError

MAX_INSTANCES = 64
_LOCK_DIR = Path(tempfile.gettempdir()) / "hil-landing-launch"


class InstanceLock:
    """An instance number held until :meth:`release` (or the process's end)."""

    def __init__(self, kind: str, number: int, fd: int) -> None:
        self.kind = kind
        self.number = number
        self._fd: int | None = fd

    def release(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)  # closing the descriptor drops the flock


def acquire_instance(kind: str, first: int = 0, lock_dir: Path | None = None) -> InstanceLock:
    """The lowest free instance number >= ``first`` for SITLs of ``kind``."""
    folder = lock_dir or _LOCK_DIR
    folder.mkdir(parents=True, exist_ok=True)
    for number in range(first, MAX_INSTANCES):
        fd = os.open(folder / f"{kind}-{number}.lock", os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return InstanceLock(kind, number, fd)
    raise LaunchError(f"all {MAX_INSTANCES} {kind} SITL instances are in use on this machine")
