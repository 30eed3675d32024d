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

import contextlib
import os
import signal
import uuid
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

from ...core.errors import SweepError

# multiprocessing and concurrent.futures are imported where a local pool starts: the
# command line's parser reads EXECUTORS, and every command would pay for them.
if TYPE_CHECKING:
    from concurrent.futures import ProcessPoolExecutor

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

    def run(self, fn: Callable[..., Any], tasks: Sequence[tuple]) -> Iterator[Outcome]:
        for index, args in enumerate(tasks):
            try:
                result = fn(*args)
            except Exception as exc:
                yield index, None, exc
            else:
                yield index, result, None


# What the forkserver imports before it forks workers: the heavy third-party modules,
# not arsmc. The forkserver is a ``python -c`` whose sys.path starts with the current
# directory, so in a source checkout with the package installed from it (pip install .)
# it would import the checkout's arsmc, not the one this process runs: its workers then
# ran without the built extension, on the Python path, and a sweep's table differed from
# an inline one in the last bits. A worker imports arsmc itself, after it has taken this
# process's sys.path and directory (about 0.7 s once per worker).
_PRELOAD = ["numpy", "scipy.interpolate", "scipy.optimize", "pinocchio", "numba"]


def _context():
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:  # safe with threads, and forks from preloaded modules
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(_PRELOAD)
        return context
    return multiprocessing.get_context("spawn")


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended (a zombie, not yet reaped, has ended too)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    try:
        with open(f"/proc/{pid}/stat", "rb") as handle:
            return handle.read().rsplit(b")", 1)[1].split()[0] in (b"Z", b"X")
    except (OSError, IndexError):
        return False


def _worker_start(parent: int, interval: float = 0.1) -> None:
    """In each worker: leave Ctrl-C to the sweep (which stops the workers itself), and
    exit as soon as the sweep's process is gone, even killed with SIGKILL, so that no
    worker outlives it (nor, through it, the forkserver and the resource tracker)."""
    import signal
    import threading
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    started_by = os.getppid()  # the forkserver, which ends when the sweep does

    def watch() -> None:
        while os.getppid() == started_by and not _gone(parent):
            time.sleep(interval)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="arsmc-parent-watch").start()


def _stop_forkserver() -> None:
    """End multiprocessing's forkserver now (it forks no more workers for this sweep)."""
    import contextlib
    from multiprocessing import forkserver

    stop = getattr(forkserver._forkserver, "_stop", None)
    if stop is not None:
        with contextlib.suppress(Exception):
            stop()


class LocalExecutor(Executor):
    """Worker processes on this machine.

    A worker that dies (killed, out of memory) breaks the whole process pool, and the
    pool fails every task it had in flight. Those tasks are not all guilty: they are
    run again, one at a time, in a new pool; a task that breaks a pool while it runs
    alone is the one that killed its worker, and only it is yielded as failed.

    Args:
        workers: Number of processes; all cores by default.
    """

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        check_executor(self.name, workers=workers)
        self._workers = int(workers) if workers is not None else (os.cpu_count() or 1)
        self._executor: ProcessPoolExecutor | None = None
        self._abandoned = False

    @property
    def workers(self) -> int:
        return self._workers

    @property
    def description(self) -> str:
        return f"local, {self.workers} process{'es' if self.workers > 1 else ''}"

    def _pool(self) -> ProcessPoolExecutor:
        from concurrent.futures import ProcessPoolExecutor

        if self._executor is None:
            self._executor = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=_context(),
                initializer=_worker_start,
                initargs=(os.getpid(),),
            )
        return self._executor

    def _kill(self) -> None:
        """Stop the workers now (their batches are lost: the sweep stores them later)."""
        pool = self._executor
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(1.0)
            if process.is_alive():
                process.kill()
                process.join(1.0)

    def close(self) -> None:
        if self._executor is not None:
            if self._abandoned:  # stopped early: the batches in flight are not waited for
                self._kill()  # the pool sees its workers die, fails what it had, and ends
                self._executor.shutdown(wait=True)
                _stop_forkserver()  # else it waits for this process to exit
            else:
                self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def run(self, fn: Callable[..., Any], tasks: Sequence[tuple]) -> Iterator[Outcome]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        waiting = deque(enumerate(tasks))
        suspects: deque[tuple[int, tuple]] = deque()  # in flight when a worker died
        running: dict[Any, tuple[int, tuple]] = {}
        self._abandoned = False
        finished = False
        try:
            while waiting or suspects or running:
                pool = self._pool()
                queue = suspects if suspects else waiting
                # Suspects one at a time, until each is cleared or found guilty.
                limit = 1 if suspects else 2 * self.workers
                try:
                    while queue and len(running) < limit:
                        index, args = queue[0]
                        running[pool.submit(fn, *args)] = (index, args)
                        queue.popleft()
                except BrokenProcessPool:
                    # A worker died after the last wait, while the others finished: the
                    # pool went with what it had in flight, and takes no more tasks.
                    suspects.extend(sorted(running.values(), key=lambda x: x[0]))
                    running.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    self._executor = None
                    continue
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                alone = len(running) == 1
                broken = []
                for future in done:
                    index, args = running.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool as exc:
                        broken.append((index, args, exc))
                    except Exception as exc:
                        yield index, None, exc
                    else:
                        yield index, result, None
                if broken:  # a worker died: the pool is gone with what it had in flight
                    lost = broken + [(i, a, None) for i, a in running.values()]
                    running.clear()
                    pool.shutdown(wait=False, cancel_futures=True)
                    self._executor = None
                    if alone:
                        index, _, exc = broken[0]  # type: ignore[misc]
                        yield index, None, exc or BrokenProcessPool("its worker process died")
                    else:
                        suspects.extend((i, a) for i, a, _ in sorted(lost, key=lambda x: x[0]))
            finished = True
        finally:
            if not finished:  # interrupted (Ctrl-C, SIGTERM, an error in the caller)
                self._abandoned = True  # close() stops the workers without waiting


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
        self._abandoned = False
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

    def run(self, fn: Callable[..., Any], tasks: Sequence[tuple]) -> Iterator[Outcome]:
        from dask.distributed import as_completed

        token = uuid.uuid4().hex[:8]
        futures = [
            self.client.submit(fn, *args, key=f"arsmc-sweep-{token}-{i}", pure=False)
            for i, args in enumerate(tasks)
        ]
        index = {future.key: i for i, future in enumerate(futures)}
        self._abandoned = False
        finished = False
        try:
            for future in as_completed(futures):
                try:
                    result = future.result()
                except Exception as exc:
                    yield index[future.key], None, exc
                else:
                    yield index[future.key], result, None
                future.release()
            finished = True
        finally:
            if not finished:  # interrupted (Ctrl-C, SIGTERM, an error in the caller)
                self._abandoned = True  # close() stops the local workers without waiting
            self.client.cancel([f for f in futures if not f.done()])

    def close(self) -> None:
        if self._abandoned and self.cluster is not None:
            self._kill_workers()
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def _kill_workers(self) -> None:
        """End the LocalCluster's worker processes at once: a worker busy in a run does
        not leave it when asked to close (the cluster waits 4 s and more before it kills
        it), and nothing a worker holds is kept. Each nanny is told first that its
        worker's end is expected, so that it does not start a new one."""
        cluster = self.cluster
        for nanny in list(cluster.workers.values()) if cluster is not None else []:
            with contextlib.suppress(Exception):
                nanny.close_gracefully()  # no restart when its worker process ends
            pid = getattr(nanny, "pid", None)
            if pid:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)


EXECUTORS = ("local", "dask", "inline")
"""Where a sweep's batches may run: local processes, a Dask cluster, or inline in this process."""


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
    if scheduler:
        _check_address(scheduler)
    if workers is not None and int(workers) < 1:
        raise SweepError(f"--workers must be at least 1 (or left out: all cores), got {workers}")


def _check_address(address: str) -> None:
    """Refuse a scheduler address that Dask cannot parse, before anything is made."""
    try:
        from distributed.comm import parse_address, parse_host_port
    except ImportError:
        raise SweepError(
            "the dask executor needs dask.distributed: pip install 'arsmc[dask]'"
        ) from None
    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls", "ws", "wss"):
            parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise SweepError(
            f"--scheduler: '{address}' is not a scheduler address ({exc}); "
            "expected e.g. tcp://127.0.0.1:8786"
        ) from None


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
