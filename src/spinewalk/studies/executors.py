"""One executor layer for every batch of runs: sweeps, basins, the resonance study, brute-force
diagrams and optimisers.

An executor runs ``fn(*task.args)`` for each :class:`Task` and hands every result to a callback in
the calling process, as the tasks finish (in any order)::

    with choose_executor(workers=2) as ex:
        lost = ex.map_blocks(fn, tasks, on_result)   # on_result(task, result), in this process

(or :func:`map_ordered` for a list of results in task order). ``fn`` must be a module-level
function (it is pickled to the workers), and its arguments plain picklable values.

- :class:`InProcess` (``workers=1``): one task after the other in this process.
- :class:`LocalProcesses` (``workers=N``, default all cores): worker processes forked from a
  forkserver; a dead worker costs only its task, which is retried (given up after ``MAX_TRIES``).
- :class:`DaskCluster` (``scheduler=`` address, or ``dask_local=N`` for a LocalCluster).

Interrupts: Ctrl-C (SIGINT) is never a result. ``map_blocks`` stops at once - the task in progress
is dropped, worker processes are killed, a cluster's tasks cancelled - and raises a plain
KeyboardInterrupt; a second Ctrl-C while it stops cannot hang or interrupt the cleanup. A
KeyboardInterrupt that compiled code turned into a SystemError ("returned a result with an
exception set") counts as the interrupt it is (:func:`is_interrupt`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any

from .._version import __version__
from ..model.params import ParameterError
from ._processes import (
    follow_driver,
    kill_pool,
    mp_context,
    spawned_children_ignore_sigint,
    start_forkserver,
    without_main,
)
from .interrupts import (
    clean_interrupts,
    is_interrupt,
    raise_if_interrupt,
    sigint_deferred,
    sigint_held,
    sigint_noted,
)

log = logging.getLogger(__name__)

MAX_TRIES = 3  # a task whose worker dies this often is given up (the other tasks go on)
CONNECT_TIMEOUT = "15s"  # to reach a Dask scheduler: a busy one can take seconds to answer


@dataclass(frozen=True)
class Task:
    """One unit of work: ``fn(*args)``; ``key`` names it (results, failures), ``size`` counts its
    points (for progress)."""

    key: int
    args: tuple
    size: int = 1


@dataclass
class ExecutorStats:
    """What happened to the workers: for progress bars and a result's attrs."""

    retries: int = 0
    worker_restarts: int = 0
    failed: list[int] = field(default_factory=list)  # keys of the tasks given up


class WorkersLost(RuntimeError):
    """Some tasks were given up because their workers kept dying."""

    def __init__(self, message: str, keys: Sequence[int]):
        super().__init__(message)
        self.keys = list(keys)


# ---- the executors ------------------------------------------------------------------------------


class Executor:
    """The interface: a context manager (``with`` starts and stops the workers) whose
    :meth:`map_blocks` runs tasks. Subclasses provide ``_results`` and ``_abort``."""

    name = "executor"

    def __init__(self) -> None:
        self.stats = ExecutorStats()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        with sigint_held():  # a Ctrl-C while closing comes after, as KeyboardInterrupt
            self.close(graceful=exc[0] is None)
        return False

    def close(self, graceful: bool = True) -> None:
        """Stop the workers (``graceful``: let them finish; else at once)."""

    def map_blocks(self, fn: Callable[..., Any], tasks: Iterable[Task],
                   on_result: Callable[[Task, Any], None]) -> list[int]:
        """Run ``fn(*task.args)`` for every task; call ``on_result(task, result)`` here, in this
        process, as each finishes. Tasks are drawn from ``tasks`` lazily (a generator is fine).

        Returns the keys of the tasks given up (their workers kept dying); an exception raised
        by ``fn`` or ``on_result`` stops everything and is raised here. On Ctrl-C: stops the
        workers at once (the tasks in progress are lost, no result is made of them) and raises
        KeyboardInterrupt.
        """
        first_failed = len(self.stats.failed)
        try:
            with sigint_noted() as noted:
                for task, result in self._results(fn, iter(tasks)):
                    if noted[0]:  # an interrupt the task swallowed: its result is not one
                        raise KeyboardInterrupt
                    on_result(task, result)
        except BaseException as err:
            with sigint_deferred() as again:
                self._abort()
            if isinstance(err, KeyboardInterrupt):
                raise
            if is_interrupt(err) or again[0]:
                raise KeyboardInterrupt from None
            raise
        return self.stats.failed[first_failed:]

    def _results(self, fn, tasks: Iterator[Task]) -> Iterator[tuple[Task, Any]]:
        raise NotImplementedError

    def _abort(self) -> None:
        """Stop every worker now (an interrupt or an error): nothing more will be collected."""


class InProcess(Executor):
    """Runs tasks one after the other in the calling process (``workers=1``)."""

    name = "in-process"

    def _results(self, fn, tasks):
        for task in tasks:
            try:
                result = fn(*task.args)
            except Exception as err:
                raise_if_interrupt(err)
                raise
            yield task, result


class LocalProcesses(Executor):
    """``n`` worker processes, each its own one-process pool.

    One pool per worker because a ProcessPoolExecutor whose worker dies breaks as a whole and
    fails every task in flight; with one pool per worker, only the dead worker's task (and the
    one queued behind it) go back to the queue, and only the running one is charged a try.
    """

    name = "local processes"
    DEPTH = 2  # tasks queued per worker, so it never waits for the driver between two

    def __init__(self, n: int):
        super().__init__()
        self.n = n
        self.ctx = mp_context()
        self.pools: list[ProcessPoolExecutor | None] = [None] * n

    def close(self, graceful: bool = True) -> None:
        for slot, pool in enumerate(self.pools):
            if pool is not None:
                if graceful:
                    pool.shutdown(wait=True, cancel_futures=True)
                else:
                    kill_pool(pool)
            self.pools[slot] = None

    def _abort(self) -> None:
        self.close(graceful=False)

    def _pool(self, slot: int) -> ProcessPoolExecutor:
        if self.pools[slot] is None:
            start_forkserver(self.ctx)
            self.pools[slot] = ProcessPoolExecutor(max_workers=1, mp_context=self.ctx,
                                                   initializer=follow_driver,
                                                   initargs=(os.getpid(),))
        return self.pools[slot]

    def _results(self, fn, tasks):
        queue: deque[Task] = deque()
        tries: dict[int, int] = {}
        queued: list[deque] = [deque() for _ in range(self.n)]  # futures per slot, FIFO
        owner: dict[Any, tuple[int, Task]] = {}

        def next_task() -> Task | None:
            if queue:
                return queue.popleft()
            return next(tasks, None)

        exhausted = False
        while True:
            # Round-robin, one level of depth at a time: with few tasks, every worker gets one.
            for depth, slot in ((d, s) for d in range(1, self.DEPTH + 1) for s in range(self.n)):
                if not exhausted and len(queued[slot]) < depth:
                    task = next_task()
                    if task is None:
                        exhausted = True
                        break
                    try:
                        # The pool starts its process on first submit; a Ctrl-C waits until
                        # the pool knows that process (and can kill it).
                        with sigint_held(), without_main():
                            fut = self._pool(slot).submit(fn, *task.args)
                    except BrokenProcessPool:  # it died before its futures said so
                        queue.appendleft(task)
                        self._restart(slot, queued, owner, queue, tries)
                        break
                    queued[slot].append(fut)
                    owner[fut] = (slot, task)
            if not owner:
                if queue or not exhausted:
                    continue  # a pool broke at submit: its tasks are queued again
                return
            finished, _ = wait(list(owner), return_when=FIRST_COMPLETED)
            for fut in finished:
                if fut not in owner:
                    continue  # already requeued with its broken pool
                slot, task = owner[fut]
                exc = fut.exception()
                if exc is None:
                    del owner[fut]
                    queued[slot].remove(fut)
                    yield task, fut.result()
                elif isinstance(exc, BrokenProcessPool):
                    self._restart(slot, queued, owner, queue, tries)
                    exhausted = False
                else:
                    raise exc

    def _restart(self, slot, queued, owner, queue, tries) -> None:
        """The slot's worker died: its running task is charged a try, and it and the task
        queued behind it go back to the front of the queue (or the task is given up)."""
        lost = [owner.pop(f)[1] for f in queued[slot]]
        queued[slot].clear()
        pool, self.pools[slot] = self.pools[slot], None
        if pool is not None:
            kill_pool(pool)  # its worker is dead; this reaps it and joins the pool's thread
        self.stats.worker_restarts += 1
        if not lost:
            return  # it died idle: nothing to redo
        running = lost[0]
        tries[running.key] = tries.get(running.key, 0) + 1
        self.stats.retries += 1
        for task in reversed(lost):
            if task is running and tries[task.key] >= MAX_TRIES:
                log.warning("task %d: its worker died %d times; giving it up", task.key,
                            MAX_TRIES)
                self.stats.failed.append(task.key)
                continue
            queue.appendleft(task)


class DaskCluster(Executor):
    """Tasks on a Dask distributed cluster: an existing one (``scheduler`` address) or a
    LocalCluster of ``n_local`` single-threaded worker processes started here.

    The scheduler reschedules a dead worker's task itself; a task that kills workers
    ``distributed.scheduler.allowed-failures`` times comes back as KilledWorker and is given up.
    """

    name = "dask"

    def __init__(self, scheduler: str | None = None, n_local: int | None = None):
        super().__init__()
        self.scheduler, self.n_local = scheduler, n_local
        self.client = self.cluster = None
        self._spawning: contextlib.ExitStack | None = None  # the LocalCluster's spawn wrapper
        self._futures: dict = {}

    def __enter__(self):
        try:
            from distributed import Client, LocalCluster
        except ImportError:  # pragma: no cover - declared dependency
            raise ParameterError("the Dask executors need 'dask[distributed]' installed") from None
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as err:
                raise ParameterError(f"cannot reach the Dask scheduler at '{self.scheduler}': "
                                     f"{err}") from None
            self._check_workers()
        else:
            # ":0": any free port for the scheduler's HTTP server (None still binds 8787, which
            # a second cluster on the machine then fights over). The nannies' worker processes
            # start with SIGINT ignored: the driver stops them on Ctrl-C. Only critical logs:
            # a task's error reaches the driver through its future, and a stopping cluster's
            # workers log lost heartbeats as errors. A Ctrl-C while the cluster starts (seconds:
            # each worker imports Dask) waits for the start to finish, so that the cluster is
            # whole and can be closed, then stops it.
            self._spawning = contextlib.ExitStack()
            self._spawning.enter_context(spawned_children_ignore_sigint())
            try:
                with sigint_held(), without_main():
                    self.cluster = LocalCluster(n_workers=self.n_local, threads_per_worker=1,
                                                processes=True, dashboard_address=":0",
                                                silence_logs=logging.CRITICAL)
                    self.client = Client(self.cluster)
            except KeyboardInterrupt:
                self.close(graceful=False)
                raise
        return self

    def _check_workers(self) -> None:
        """Workers of a cluster started elsewhere must run this spinewalk, or their results
        would not be this caller's."""
        try:
            found = self.client.run(_worker_version)
        except Exception as err:  # noqa: BLE001 - an ImportError raised on the workers
            self.client.close()
            raise ParameterError(f"the Dask workers at '{self.scheduler}' cannot run spinewalk "
                                 f"({type(err).__name__}: {err}); install it there") from None
        wrong = {w: v for w, v in found.items() if v != __version__}
        if not found or wrong:
            self.client.close()
            raise ParameterError(f"the Dask cluster at '{self.scheduler}' has "
                                 + ("no workers" if not found else
                                    f"workers with another spinewalk: {wrong} (this is "
                                    f"{__version__})"))

    def close(self, graceful: bool = True) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None
        if self._spawning is not None:
            self._spawning.close()
            self._spawning = None

    def _abort(self) -> None:
        """Cancel this caller's tasks (a shared cluster's workers go on with other work)."""
        if self.client is not None and self._futures:
            with contextlib.suppress(Exception):
                self.client.cancel(list(self._futures), force=True)
        self._futures.clear()

    def _results(self, fn, tasks):
        from distributed import KilledWorker, as_completed

        threads = max(1, sum(self.client.nthreads().values()))
        window = 2 * threads
        run = uuid.uuid4().hex[:8]
        owner = self._futures
        pending = as_completed()

        def submit(task: Task) -> None:
            fut = self.client.submit(fn, *task.args, key=f"spinewalk-task-{task.key}-{run}",
                                     pure=False)
            owner[fut] = task
            pending.add(fut)

        for task in tasks:
            submit(task)
            if len(owner) >= window:
                break
        for fut in pending:
            task = owner.pop(fut)
            try:
                result = fut.result()
            except KilledWorker:
                log.warning("task %d kept killing its Dask workers; giving it up", task.key)
                self.stats.failed.append(task.key)
                result = None
            fut.release()
            if result is not None:
                yield task, result
            nxt = next(tasks, None)
            if nxt is not None:
                submit(nxt)


def _worker_version() -> str:
    """Runs on each Dask worker: the spinewalk it imports."""
    from spinewalk._version import __version__ as version

    return version


# ---- choosing one, and the simplest use ---------------------------------------------------------


def choose_executor(workers: int | None = None, scheduler: str | None = None,
                    dask_local: int | None = None) -> Executor:
    """The executor for the options a user gave (at most one of them): ``workers`` local
    processes (default all cores; 1: this process), a Dask ``scheduler`` address, or
    ``dask_local`` workers of a LocalCluster started here."""
    chosen = [n for n, v in (("workers", workers), ("scheduler", scheduler),
                             ("dask_local", dask_local)) if v is not None]
    if len(chosen) > 1:
        raise ParameterError(f"choose one executor: {' and '.join(chosen)} were both given "
                             f"(--workers, --scheduler and --dask-local exclude each other)")
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ParameterError("--scheduler needs an address, e.g. tcp://10.0.0.5:8786")
        return DaskCluster(scheduler=scheduler)
    if dask_local is not None:
        if not isinstance(dask_local, int) or isinstance(dask_local, bool) or dask_local < 1:
            raise ParameterError(f"--dask-local needs a number of workers >= 1, got {dask_local}")
        return DaskCluster(n_local=dask_local)
    n = (os.cpu_count() or 1) if workers is None else workers
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ParameterError(f"--workers needs a number >= 1, got {workers!r}")
    return InProcess() if n == 1 else LocalProcesses(n)


def n_workers_hint(workers: int | None, dask_local: int | None) -> int:
    return dask_local or workers or os.cpu_count() or 1


def map_ordered(fn: Callable[..., Any], args: Sequence[tuple], *, workers: int | None = None,
                scheduler: str | None = None, dask_local: int | None = None,
                on_result: Callable[[Task, Any], None] | None = None) -> list:
    """``[fn(*a) for a in args]`` on the chosen executor (see :func:`choose_executor`; with none
    chosen, this process), results in the order of ``args``; ``on_result(task, result)`` is
    called as each finishes (progress).

    Raises KeyboardInterrupt on Ctrl-C (workers stopped) and WorkersLost when tasks had to be
    given up. This is the call for brute-force diagrams, basins and optimisers' batches.
    """
    out: list = [None] * len(args)

    def keep(task: Task, result: Any) -> None:
        out[task.key] = result
        if on_result is not None:
            on_result(task, result)

    tasks = [Task(i, tuple(a)) for i, a in enumerate(args)]
    if workers is None and scheduler is None and dask_local is None:
        workers = 1
    with choose_executor(workers, scheduler, dask_local) as executor:
        lost = executor.map_blocks(fn, tasks, keep)
    if lost:
        raise WorkersLost(f"{len(lost)} of {len(tasks)} tasks were given up after their workers "
                          f"died {MAX_TRIES} times", lost)
    return out


__all__ = ["CONNECT_TIMEOUT", "MAX_TRIES", "DaskCluster", "Executor", "ExecutorStats", "InProcess",
           "LocalProcesses", "Task", "WorkersLost", "choose_executor", "clean_interrupts",
           "is_interrupt", "map_ordered", "n_workers_hint", "raise_if_interrupt"]
