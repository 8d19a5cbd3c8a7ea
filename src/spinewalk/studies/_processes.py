"""Worker processes for the local executor: how they start (a forkserver that ignores Ctrl-C),
how they follow their driver, and how they are killed at once."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import select
import shlex
import signal
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from .interrupts import main_thread

JOIN_TIMEOUT_S = 5.0  # for a killed worker to be reaped; it is SIGKILLed, so this is ample


@contextlib.contextmanager
def without_main():
    """Start worker processes without re-running the caller's ``__main__`` in them.

    spawn and forkserver children re-import the main module (so that functions defined there
    unpickle); workers here only ever run a module-level function on plain values, so that import is
    pure cost - and in a script without an ``if __name__ == "__main__"`` guard it would run the
    whole script again in every worker. multiprocessing decides from ``__main__.__spec__`` and
    ``__file__`` at process start; hide both for that moment.
    """
    main = sys.modules.get("__main__")
    saved = {k: main.__dict__[k] for k in ("__spec__", "__file__")
             if main is not None and k in main.__dict__}
    try:
        if main is not None:
            main.__dict__.pop("__file__", None)
            main.__spec__ = None
        yield
    finally:
        if main is not None:
            main.__dict__.update(saved)
            if "__spec__" not in saved:
                main.__dict__.pop("__spec__", None)


def follow_driver(driver: int) -> None:
    """Worker initializer: exit when the driver process ends, however it ends.

    A pool's workers wait for work on a pipe whose write end they hold themselves, so a driver
    killed with SIGKILL would leave them (and the forkserver they keep alive) asleep forever. A
    daemon thread waits on the driver's pidfd (Linux), or polls it elsewhere, and exits the
    worker when it is gone; a block in progress is lost either way (its driver cannot store it).
    Ctrl-C reaches the whole process group: the driver handles it (and stops the workers), so
    workers ignore it instead of printing a traceback each.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        try:
            fd = os.pidfd_open(driver)
        except (AttributeError, OSError):
            fd = None
        if fd is not None:
            select.select([fd], [], [])  # readable once the process has ended
        else:
            while True:
                try:
                    os.kill(driver, 0)
                except ProcessLookupError:
                    break
                except PermissionError:
                    pass
                time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, name="spinewalk-driver-watch", daemon=True).start()


def mp_context():
    """forkserver where there is one: workers fork from a clean server that has imported
    spinewalk once (fast to start, and no threads of the driver - zarr's event loop, the progress
    bar - are forked); spawn elsewhere."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["spinewalk.studies.sweep", "spinewalk._warm"])
        return ctx
    return multiprocessing.get_context("spawn")


@contextlib.contextmanager
def children_ignore_sigint():
    """While inside (in the main thread), SIGINT is ignored, so that processes started meanwhile
    ignore it for good: an ignored signal stays ignored through exec, and Python (and asyncio's
    runner) then install no handler for it. Ctrl-C reaches the whole process group, and workers
    that took it would print their own KeyboardInterrupt tracebacks; the driver stops them. A
    Ctrl-C while inside is lost (the price of that): keep the block to process starts."""
    if not main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def spawned_children_ignore_sigint():
    """While inside, every process that multiprocessing spawns, from any thread, starts with
    SIGINT ignored, and this process keeps its own SIGINT handler.

    A Dask LocalCluster's nannies spawn their worker processes from the cluster's threads, for
    seconds after it was asked to start (each worker imports Dask), and a signal's disposition
    can be changed from the main thread only: ignoring SIGINT here for that long
    (:func:`children_ignore_sigint`) would swallow a Ctrl-C typed meanwhile. Instead the spawned
    interpreter is started through a two-line shell script that ignores SIGINT and then execs
    Python: an ignored signal stays ignored through exec, and Python then installs no handler for
    it, so a worker never prints a KeyboardInterrupt (Ctrl-C reaches the whole process group; the
    driver stops the workers). The script lives in a temporary directory for as long as the
    block lasts (a nanny restarts a dead worker through it)."""
    from multiprocessing import spawn

    with tempfile.TemporaryDirectory(prefix="spinewalk-spawn-") as tmp:
        wrapper = Path(tmp) / "python"
        wrapper.write_text(f"#!/bin/sh\ntrap '' INT\nexec {shlex.quote(sys.executable)} \"$@\"\n")
        wrapper.chmod(0o700)
        previous = spawn.get_executable()
        spawn.set_executable(str(wrapper))
        try:
            yield
        finally:
            spawn.set_executable(previous)


def start_forkserver(ctx) -> None:
    """Start the forkserver (if it is one and not running yet) with SIGINT ignored.

    Ctrl-C reaches the whole process group. The server ignores SIGINT only once it has imported
    its preload modules (a second or more), and its workers only once their initializer ran; a
    Ctrl-C before would print their KeyboardInterrupt tracebacks. An ignored signal stays
    ignored through exec (and Python then installs no handler for it), so the server and every
    worker forked from it never see it. (A Ctrl-C in the millisecond of the spawn itself is
    lost: the price of that.)"""
    if ctx.get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    _start_resource_tracker_quietly()
    # The server records the main module's path at its start.
    with children_ignore_sigint(), without_main():
        forkserver.ensure_running()


def _start_resource_tracker_quietly() -> None:
    """Start multiprocessing's resource tracker (which the forkserver would start) with its
    stderr on /dev/null. The tracker reports at exit every semaphore its parent left
    registered. After a Ctrl-C the driver exits while a pool's manager thread may be between
    unlinking a queue's semaphore and unregistering it. The tracker then prints a "leaked
    semaphore" warning and a "No such file or directory" traceback for a semaphore that is
    already gone: four lines after the one the CLI promises. Seen under load, 1 run in 6 of
    tests/test_cli_interrupt.py::test_basin_interrupt_in_worker_processes. The tracker's
    messages are about its own bookkeeping only; the workers keep the driver's stderr."""
    from multiprocessing import resource_tracker

    sys.stderr.flush()
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        resource_tracker.ensure_running()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def kill_pool(pool: ProcessPoolExecutor) -> None:
    """Kill a pool's worker at once and reap it (its task is lost), so that nothing - neither
    the pool's manager thread nor the interpreter's exit, which joins it - waits for a task to
    finish. CPython keeps the workers in ``_processes`` (3.14 adds ``kill_workers()``)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    # Taken before shutdown(wait=False), which drops the pool's reference to its manager thread.
    # That thread must be joined here: left running, it closes its wake-up pipe while the
    # interpreter's exit writes to it ("Exception ignored ... Bad file descriptor").
    manager = getattr(pool, "_executor_manager_thread", None)
    for proc in procs:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            proc.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(OSError, ValueError, AttributeError, AssertionError):
            proc.join(JOIN_TIMEOUT_S)
    if manager is not None and manager.is_alive():
        manager.join(JOIN_TIMEOUT_S)
