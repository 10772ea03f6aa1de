"""Where trials run: this machine's process pool, or a Dask cluster.

An engine takes trial tasks and yields ``(task, result)`` as each trial finishes, in whatever
order they finish; the caller writes the row. Trials are independent and seeded by their task,
so a row does not depend on the engine, the number of workers or where a trial ran.

- :class:`LocalEngine`: trials in this process (one worker) or in a pool of spawned worker
  processes on this machine (the default).
- :class:`DaskEngine`: trials as tasks of Dask's ``distributed`` scheduler: a ``LocalCluster``
  of worker processes that the engine starts and stops, or a running cluster at a scheduler's
  address (``dask scheduler`` / ``dask worker``, ``dask-jobqueue``: docs/sweeps.md). Dask runs a
  task again elsewhere when its worker dies, so a killed worker costs its trial's time, not the
  trial; the row is written here, once, from the result that comes back.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from contextlib import ExitStack
from typing import TYPE_CHECKING, Protocol

from protocol.errors import HilLandingError

if TYPE_CHECKING:
    from companion.campaign.runner import TrialTask
    from companion.live import ViewSink
    from companion.result import LandingResult

ENGINES = ("local", "dask")
MALLOC_TRIM_KEY = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"


class EngineError(HilLandingError):
    """The engine cannot run trials (no such scheduler, Dask not installed, ...)."""


class Engine(Protocol):
    def run(self, tasks: Sequence["TrialTask"]) -> Iterator[tuple["TrialTask", "LandingResult"]]:
        """Each task's trial, yielded as it finishes."""
        ...


class LocalEngine:
    """Trials on this machine: in this process with one worker, else in a process pool."""

    def __init__(self, workers: int, view: "ViewSink | None" = None) -> None:
        self.workers = workers
        self._view = view

    def run(self, tasks: Sequence["TrialTask"]) -> Iterator[tuple["TrialTask", "LandingResult"]]:
        from companion.campaign.runner import run_trial

        if self.workers == 1 or len(tasks) <= 1:
            for task in tasks:
                yield run_trial(task, self._view)
            return
        ctx = multiprocessing.get_context("spawn")  # no inherited threads or sockets
        with ExitStack() as stack:
            pool_options = {}
            if self._view is not None:
                from companion.live.relay import relayed

                messages = stack.enter_context(relayed(ctx, self._view))
                pool_options = {"initializer": _init_worker, "initargs": (messages,)}
            pool = stack.enter_context(ctx.Pool(min(self.workers, len(tasks)), **pool_options))
            yield from pool.imap_unordered(_run_trial_in_worker, tasks)


_worker_view: "ViewSink | None" = None  # a pool worker's live-view sink (set by its initializer)


def _init_worker(messages: object) -> None:
    from companion.live.relay import QueueSink

    global _worker_view
    _worker_view = QueueSink(messages)  # type: ignore[arg-type]


def _run_trial_in_worker(task: "TrialTask") -> tuple["TrialTask", "LandingResult"]:
    from companion.campaign.runner import run_trial

    return run_trial(task, _worker_view)


class DaskEngine:
    """Trials on Dask: ``scheduler`` (``tcp://HOST:8786``) is a running cluster's; without it
    a ``LocalCluster`` of ``workers`` single-threaded worker processes is started here and
    stopped when the run ends. Workers need this project installed (same version)."""

    def __init__(self, workers: int, scheduler: str | None = None,
                 on_client: Callable[[object], None] | None = None) -> None:
        self.workers = workers
        self.scheduler = scheduler
        self._on_client = on_client  # sees the Dask client once connected (tests kill workers)

    def run(self, tasks: Sequence["TrialTask"]) -> Iterator[tuple["TrialTask", "LandingResult"]]:
        try:
            from distributed import Client, LocalCluster, as_completed
        except ImportError:  # pragma: no cover - a dependency of the project
            raise EngineError("--engine dask needs Dask's distributed package "
                              "(pip install 'dask[distributed]')") from None
        from companion.campaign.runner import run_trial

        if not tasks:
            return
        with ExitStack() as stack:
            if self.scheduler is None:
                import dask

                # Dask's nannies start workers with MALLOC_TRIM_THRESHOLD_ set, which makes
                # glibc map and unmap every frame-sized buffer: trials ran 40-50 % slower
                # (docs/sweeps.md). The other variables it sets (one BLAS thread) stay.
                with dask.config.set({MALLOC_TRIM_KEY: None}):
                    cluster = stack.enter_context(LocalCluster(
                        n_workers=min(self.workers, len(tasks)), threads_per_worker=1,
                        processes=True, dashboard_address=None))
                address = cluster.scheduler_address
            else:
                address = self.scheduler
            try:
                client = stack.enter_context(Client(address, timeout="10s"))
            except (OSError, TimeoutError) as exc:
                raise EngineError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
            if self._on_client is not None:
                self._on_client(client)
            # one task a trial, named by it: a rerun after a lost worker is the same task
            futures = [client.submit(run_trial, task, key=f"trial-{task.cell}-{task.trial}",
                                     pure=False) for task in tasks]
            for future in as_completed(futures):
                yield future.result()
                future.release()


def make_engine(name: str, workers: int, *, scheduler: str | None = None,
                view: "ViewSink | None" = None) -> Engine:
    """The engine called ``name`` ("local" or "dask")."""
    if name not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {name!r}")
    if name == "local":
        if scheduler is not None:
            raise ValueError("--scheduler goes with --engine dask")
        return LocalEngine(workers, view)
    if view is not None:
        raise ValueError("--view shows trials of this machine's workers: use --engine local")
    return DaskEngine(workers, scheduler)
