"""Fixtures shared across the test folders: a virtual X server, and a fresh interpreter for code
that must not run inside pytest's own process."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
from collections.abc import Callable, Iterator

import pytest

# Several tests stop the processes they start with SIGINT (a Ctrl-C), and children inherit an
# ignored SIGINT: pytest started as a background job (`nohup ... &`) has it ignored. A handler
# of our own is reset to the default in a child, so they stop as they would from a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def xvfb() -> Iterator[str]:
    """A real X server without a screen (Xvfb), on a display number it picks itself."""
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
def fresh_python() -> Callable[..., subprocess.CompletedProcess]:
    """Run a script in a new interpreter: ``fresh_python(code, *args, env=...)``.

    Tk never closes its X connection: once a test's Xvfb has gone, the next Tk window in the
    same process dies of an X I/O error (exit 1, taking pytest with it). Display code therefore
    runs in its own interpreter.
    """

    def run(code: str, *args: str, env: dict[str, str] | None = None,
            timeout_s: float = 60.0) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args],
                              capture_output=True, text=True, timeout=timeout_s,
                              env={**os.environ, **(env or {})}, check=False)

    return run
