"""One SITL process behind a small interface: start, wait for its HEARTBEAT, reset, stop.

The launcher runs whatever :class:`LaunchPlan` it is given: PX4 SITL, ArduPilot SITL and the
built-in vehicle (``hil-landing sitl``) differ only in the plan (command line, environment,
files to write, the URL the companion connects to), so the built-in vehicle in its own process
exercises the same start / wait / reset / stop code as the real autopilots.

No orphans: the child runs in its own session (a Ctrl-C in the terminal reaches only us; we
pass it on), is asked to stop with SIGINT and killed if it does not exit, and on Linux gets
SIGTERM from the kernel should this process die first (``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import ctypes
import logging
import os
import signal
import subprocess
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO

from companion.clock import WallClock
from companion.fc import FlightControllerError, NotConnectedError, open_flight_controller
from companion.launch.errors import LaunchError, LaunchTimeout
from companion.launch.instances import InstanceLock

log = logging.getLogger(__name__)

_PR_SET_PDEATHSIG = 1
_LOG_TAIL_BYTES = 2000
_PROBE_POLL_S = 0.05


@dataclass(frozen=True, slots=True)
class LaunchPlan:
    """What to run and where the companion finds it.

    ``env`` is added to this process's environment; ``files`` (path -> text) are written before
    each start (ArduPilot's parameter file); ``stale`` files are removed before each start
    (what an earlier run saved and must not carry over: PX4's parameters); ``cwd`` is created
    when missing.
    """

    name: str
    command: tuple[str, ...]
    fc_url: str
    env: Mapping[str, str] = field(default_factory=dict)
    cwd: str | None = None
    files: Mapping[str, str] = field(default_factory=dict)
    stale: tuple[str, ...] = ()


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the parent dies (Linux; elsewhere a no-op), and
    SIGINT back to its default: a companion started from a shell that ignores SIGINT (a
    background job) would pass that on, and the clean stop (SIGINT) would end in SIGKILL."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


class Launcher:
    """A SITL process run from ``plan``. ``with Launcher(plan) as sitl:`` starts it and waits
    for its HEARTBEAT; leaving the block stops it and releases its instance number."""

    def __init__(self, plan: LaunchPlan, *, boot_timeout_s: float = 60.0,
                 stop_timeout_s: float = 5.0, instance: InstanceLock | None = None) -> None:
        if not plan.command:
            raise ValueError("a launch plan needs a command line")
        if not (boot_timeout_s > 0 and stop_timeout_s > 0):
            raise ValueError("boot_timeout_s and stop_timeout_s must be > 0")
        self.plan = plan
        self.boot_timeout_s = boot_timeout_s
        self.stop_timeout_s = stop_timeout_s
        self.instance = instance
        self.starts = 0  # how many times the process was started (resets included)
        self._process: subprocess.Popen | None = None
        self._output: IO[bytes] | None = None

    @property
    def fc_url(self) -> str:
        return self.plan.fc_url

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def start(self) -> None:
        """Start the process (not waiting for it); a LaunchError when it cannot be executed."""
        if self.running:
            raise LaunchError(f"{self.plan.name} is already running (pid {self.pid})")
        plan = self.plan
        if plan.cwd:
            Path(plan.cwd).mkdir(parents=True, exist_ok=True)
        for path in plan.stale:
            Path(path).unlink(missing_ok=True)
        for path, text in plan.files.items():
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(text)
        self._output = tempfile.TemporaryFile(prefix="hil-landing-sitl-")
        try:
            self._process = subprocess.Popen(
                plan.command, cwd=plan.cwd, env={**os.environ, **plan.env},
                stdin=subprocess.DEVNULL, stdout=self._output, stderr=subprocess.STDOUT,
                start_new_session=True, preexec_fn=_die_with_parent)
        except OSError as exc:
            self._output.close()
            self._output = None
            raise LaunchError(f"cannot start {plan.name} ({plan.command[0]}): "
                              f"{exc.strerror or exc}") from exc
        self.starts += 1
        log.info("started %s (pid %d): %s", plan.name, self._process.pid, " ".join(plan.command))

    def wait_ready(self, timeout_s: float | None = None) -> float:
        """Wait until an autopilot HEARTBEAT arrives on ``fc_url``; returns the seconds waited.

        A LaunchError (with the end of the process's output) if it exits first, LaunchTimeout
        if no HEARTBEAT comes within ``timeout_s`` (default ``boot_timeout_s``).
        """
        timeout_s = self.boot_timeout_s if timeout_s is None else timeout_s
        started = time.monotonic()
        deadline = started + timeout_s
        fc = None
        try:
            while True:
                self._check_alive()
                if fc is None:
                    fc = self._try_open()
                if fc is not None and self._heard_autopilot(fc):
                    waited = time.monotonic() - started
                    log.info("%s is up on %s after %.1f s", self.plan.name, self.fc_url, waited)
                    return waited
                if time.monotonic() >= deadline:
                    raise LaunchTimeout(f"no autopilot HEARTBEAT from {self.plan.name} on "
                                        f"{self.fc_url} within {timeout_s:g} s"
                                        f"{self._output_tail()}")
                time.sleep(_PROBE_POLL_S)
        finally:
            if fc is not None:
                fc.close()

    def reset(self) -> None:
        """Between trials: restart the SITL, so every trial starts from a fresh boot."""
        self.stop()
        self.start()
        self.wait_ready()

    def stop(self) -> int | None:
        """SIGINT to the process group, SIGKILL after ``stop_timeout_s``; returns the exit code."""
        process, self._process = self._process, None
        if process is None:
            return None
        try:
            if process.poll() is None:
                _signal_group(process, signal.SIGINT)
                try:
                    process.wait(self.stop_timeout_s)
                except subprocess.TimeoutExpired:
                    log.warning("%s ignored SIGINT for %g s; killing it", self.plan.name,
                                self.stop_timeout_s)
            _signal_group(process, signal.SIGKILL)  # whatever of its group is left
            code = process.wait()
        finally:
            if self._output is not None:
                self._output.close()
                self._output = None
        log.info("stopped %s (exit code %s)", self.plan.name, code)
        return code

    def close(self) -> None:
        """Stop the process and give its instance number back."""
        try:
            self.stop()
        finally:
            if self.instance is not None:
                self.instance.release()

    def __enter__(self) -> "Launcher":
        self.start()
        try:
            self.wait_ready()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # --- helpers -----------------------------------------------------------------------

    def _check_alive(self) -> None:
        if self._process is None:
            raise LaunchError(f"{self.plan.name} is not started")
        code = self._process.poll()
        if code is not None:
            raise LaunchError(f"{self.plan.name} exited with code {code} before its HEARTBEAT "
                              f"arrived{self._output_tail()}")

    def _try_open(self):
        """The probe link, or None while it cannot open (a TCP server not listening yet)."""
        try:
            return open_flight_controller(self.fc_url, WallClock(), connect_timeout_s=0.5)
        except FlightControllerError as exc:
            log.debug("probe of %s not open yet: %s", self.fc_url, exc)
            return None

    @staticmethod
    def _heard_autopilot(fc) -> bool:
        try:
            fc.poll()
            return bool(fc.autopilot)
        except NotConnectedError:
            return False

    def _output_tail(self) -> str:
        if self._output is None:
            return ""
        self._output.flush()
        size = self._output.seek(0, os.SEEK_END)
        self._output.seek(max(0, size - _LOG_TAIL_BYTES))
        tail = self._output.read().decode(errors="replace").strip()
        return f"; its output ends: {' | '.join(tail.splitlines()[-5:])}" if tail else ""


def _signal_group(process: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(process.pid, sig)  # its own session: the group id is its pid
    except ProcessLookupError:
        pass
