"""Where batches run: in this process, in local worker processes, or on a Dask cluster.

Every executor runs the same function on the same batches, so a study gives the same
table whichever runs it. :meth:`Executor.run` yields each task's outcome as it
finishes; a task that fails in the executor itself (a worker process that died, a
lost Dask worker) is yielded with its exception, and the sweep records its runs as
``error`` rows (``retry_errors`` runs them again).

* ``inline``: one after another in this process (debugging, profiling, tests).
* ``local``: a :class:`concurrent.futures.ProcessPoolExecutor` on this machine, one
  process per core by default; at most two tasks per worker are handed out at a
  time, so a killed sweep loses little.
* ``dask``: :mod:`dask.distributed`; a ``LocalCluster`` (``workers`` processes of one
  thread each) unless ``scheduler`` gives the address of a running cluster, whose
  workers must have arsmc installed.
"""

from __future__ import annotations

import multiprocessing
import os
import uuid
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, ClassVar

from ..errors import SweepError

__all__ = [
    "EXECUTORS",
    "DaskExecutor",
    "Executor",
    "InlineExecutor",
    "LocalExecutor",
    "make_executor",
]

Outcome = tuple[int, Any, "BaseException | None"]


class Executor(ABC):
    """Runs ``fn(*args)`` for each task; a context manager that owns its workers."""

    name: ClassVar[str] = ""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:  # noqa: B027 (optional hook: most executors hold nothing)
        """Release the workers."""

    @property
    def description(self) -> str:
        """A short phrase for progress messages."""
        return self.name

    @property
    def workers(self) -> int:
        """Tasks it runs at once (the sweep makes at least that many batches)."""
        return 1

    @abstractmethod
    def run(self, fn: Callable[..., Any], tasks: Sequence[tuple]) -> Iterator[Outcome]:
        """Yield (task index, result, None), or (task index, None, exception), as tasks end."""


class InlineExecutor(Executor):
    """Every task in this process, in order."""

    name = "inline"

    def run(self, fn, tasks) -> Iterator[Outcome]:
        for index, args in enumerate(tasks):
            try:
                result = fn(*args)
            except Exception as exc:
                yield index, None, exc
            else:
                yield index, result, None


def _context():
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:  # safe with threads, and forks from a preloaded arsmc
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["arsmc.sweep.execute"])
        return context
    return multiprocessing.get_context("spawn")


class LocalExecutor(Executor):
    """Worker processes on this machine.

    Args:
        workers: Number of processes; all cores by default.
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        check_executor(self.name, workers=workers)
        self._workers = int(workers) if workers is not None else (os.cpu_count() or 1)
        self._executor: ProcessPoolExecutor | None = None

    @property
    def workers(self) -> int:
        return self._workers

    @property
    def description(self) -> str:
        return f"local, {self.workers} process{'es' if self.workers > 1 else ''}"

    def _pool(self) -> ProcessPoolExecutor:
        if self._executor is None:
            self._executor = ProcessPoolExecutor(max_workers=self.workers, mp_context=_context())
        return self._executor

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def run(self, fn, tasks) -> Iterator[Outcome]:
        waiting = deque(enumerate(tasks))
        running: dict[Any, int] = {}
        try:
            while waiting or running:
                pool = self._pool()
                while waiting and len(running) < 2 * self.workers:
                    index, args = waiting.popleft()
                    running[pool.submit(fn, *args)] = index
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                broken = False
                for future in done:
                    index = running.pop(future)
                    try:
                        yield index, future.result(), None
                    except BrokenProcessPool as exc:
                        broken = True
                        yield index, None, exc
                    except Exception as exc:
                        yield index, None, exc
                if broken:  # a worker died: what the pool had in flight is lost; start afresh
                    for index in running.values():
                        yield index, None, BrokenProcessPool("a worker process died")
                    running.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    self._executor = None
        finally:
            if running and self._executor is not None:  # interrupted: drop what is queued
                for future in running:
                    future.cancel()


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: a new LocalCluster, or the one at ``scheduler``.

    Args:
        workers: Worker processes of the LocalCluster (one thread each); all cores
            by default. Ignored with ``scheduler``.
        scheduler: Address of a running scheduler (``tcp://host:8786``).
        timeout: How long to try to reach it [s].
    """

    name = "dask"

    def __init__(
        self, workers: int | None = None, scheduler: str | None = None, timeout: float = 20.0
    ) -> None:
        check_executor(self.name, scheduler, workers)
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise SweepError(
                "the dask executor needs dask.distributed: pip install 'arsmc[dask]'"
            ) from None
        import logging

        self.cluster = None
        self.scheduler = scheduler
        try:
            if scheduler:
                self.client = Client(scheduler, timeout=f"{timeout}s")
            else:
                self.cluster = LocalCluster(
                    n_workers=int(workers) if workers is not None else (os.cpu_count() or 1),
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                )
                self.client = Client(self.cluster)
        except (OSError, TimeoutError) as exc:
            if self.cluster is not None:
                self.cluster.close()
            raise SweepError(f"cannot reach the Dask scheduler {scheduler or ''}: {exc}") from None

    def _worker_info(self) -> dict:
        return self.client.scheduler_info().get("workers", {})

    @property
    def workers(self) -> int:
        """Task slots the scheduler knows now: the workers' threads (1 each here)."""
        return max(1, sum(int(w.get("nthreads", 1)) for w in self._worker_info().values()))

    @property
    def description(self) -> str:
        where = self.scheduler or "LocalCluster"
        count = len(self._worker_info())
        return f"dask, {where}, {count} worker{'s' if count != 1 else ''}"

    def run(self, fn, tasks) -> Iterator[Outcome]:
        from dask.distributed import as_completed

        token = uuid.uuid4().hex[:8]
        futures = [
            self.client.submit(fn, *args, key=f"arsmc-sweep-{token}-{i}", pure=False)
            for i, args in enumerate(tasks)
        ]
        index = {future.key: i for i, future in enumerate(futures)}
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except Exception as exc:
                    yield index[future.key], None, exc
                else:
                    yield index[future.key], result, None
                future.release()
        finally:
            self.client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


EXECUTORS = ("local", "dask", "inline")


def check_executor(name: str, scheduler: str | None = None, workers: int | None = None) -> None:
    """Refuse an unknown executor, a scheduler given to one that is not Dask's, or a
    worker count below 1 (None: all cores).

    Raises:
        SweepError: Naming what was asked for.
    """
    if name not in EXECUTORS:
        raise SweepError(f"unknown executor '{name}'; expected one of {', '.join(EXECUTORS)}")
    if scheduler and name != "dask":
        raise SweepError(f"--scheduler is for the dask executor, not '{name}'")
    if workers is not None and int(workers) < 1:
        raise SweepError(f"--workers must be at least 1 (or left out: all cores), got {workers}")


def make_executor(name: str, workers: int | None = None, scheduler: str | None = None) -> Executor:
    """The executor called ``name`` (``local``, ``dask`` or ``inline``).

    Raises:
        SweepError: An unknown name, a scheduler given to another executor, dask
            missing, or a scheduler that cannot be reached.
    """
    check_executor(name, scheduler, workers)
    if name == "local":
        return LocalExecutor(workers)
    if name == "dask":
        return DaskExecutor(workers, scheduler)
    if name == "inline":
        return InlineExecutor()
    raise SweepError(f"unknown executor '{name}'; expected one of {', '.join(EXECUTORS)}")
