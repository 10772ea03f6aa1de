"""One asyncio event loop in a background thread, for MAVSDK's asyncio API behind a sync ABC.

MAVSDK's asyncio wrappers need a running loop (they call ``get_running_loop()`` and hand the
blocking C calls to its executor). The flight-controller ABC is synchronous, so the backend owns
one loop in one daemon thread and submits coroutines to it from the caller's thread.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import threading
from collections.abc import Coroutine
from typing import Any, TypeVar

logger = logging.getLogger(__name__)

T = TypeVar("T")


class LoopThread:
    """An event loop running in its own daemon thread until :meth:`close`."""

    def __init__(self, name: str = "mavsdk-loop") -> None:
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        asyncio.set_event_loop(self._loop)
        self._loop.run_forever()

    @property
    def running(self) -> bool:
        return self._thread.is_alive() and not self._loop.is_closed()

    def submit(self, coro: Coroutine[Any, Any, T]) -> concurrent.futures.Future[T]:
        """Schedule ``coro`` on the loop; the returned future completes in the caller's world."""
        if not self.running:
            coro.close()
            raise RuntimeError("the MAVSDK event loop is closed")
        return asyncio.run_coroutine_threadsafe(coro, self._loop)

    def run(self, coro: Coroutine[Any, Any, T], timeout_s: float) -> T:
        """Run ``coro`` and wait for it on the wall clock (setup and teardown only)."""
        future = self.submit(coro)
        try:
            return future.result(timeout=timeout_s)
        except concurrent.futures.TimeoutError:
            future.cancel()
            raise

    def close(self, timeout_s: float = 2.0) -> None:
        """Cancel what still runs on the loop, stop it and join the thread. Idempotent."""
        if not self.running:
            return

        async def cancel_all() -> None:
            tasks = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await asyncio.get_running_loop().shutdown_default_executor()  # MAVSDK's blocking calls

        try:
            self.run(cancel_all(), timeout_s)
        except (concurrent.futures.TimeoutError, RuntimeError) as exc:
            logger.warning("MAVSDK tasks did not finish within %g s: %s", timeout_s, exc)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            logger.warning("the MAVSDK event loop thread did not stop within %g s", timeout_s)
            return
        self._loop.close()
