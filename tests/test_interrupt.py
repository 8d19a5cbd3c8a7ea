"""Ctrl-C during a compiled run, and runs whose output cannot fit in memory.

Each SIGINT test runs a real child Python process: SIGINT must reach a process whose main thread
is inside the numba kernel, which a test cannot arrange inside pytest's own process.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import signal
import subprocess
import sys
import textwrap
import time

import numba
import pytest

import spinewalk as sw
from spinewalk.model.params import ParameterError

simulate_module = importlib.import_module("spinewalk.simulate")  # the module, not the function

# A child needs up to a few seconds to import spinewalk and load the numba cache on a busy machine.
START_TIMEOUT_S = 120
# After "started" the child is in its run: the long runs below take >= 10 s of kernel time.
SETTLE_S = 1.0
# The kernel polls for SIGINT after every accepted step (~10 us); Python then raises at once.
# The bound leaves room for a loaded 2-core machine.
REACT_S = 5.0
# A child that must run to its end after the signal (SIGINT ignored, or a run in another thread)
# needs its whole run: a few seconds of kernel time alone, many times that on a loaded machine.
RUN_TO_END_S = 300.0


def _child(code: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_started(proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    line = proc.stdout.readline()
    assert line.strip() == "started", (line, proc.stderr.read() if proc.poll() is not None else "")
    assert time.monotonic() < deadline
    time.sleep(SETTLE_S)


def _interrupt_and_collect(proc: subprocess.Popen,
                           timeout_s: float = REACT_S + 30) -> tuple[int, str, str, float]:
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        pytest.fail(f"the child did not end after SIGINT: {out} {err}")
    return proc.returncode, out, err, time.monotonic() - t0


LONG_RUN = """
    import time
    import spinewalk as sw
    sw.simulate(t_end=0.1)
    print("started", flush=True)
    try:
        sw.simulate(t_end=20000)
        print("finished", flush=True)
    except KeyboardInterrupt:
        print("caught KeyboardInterrupt", flush=True)
"""


def test_sigint_in_a_long_run_raises_a_catchable_keyboard_interrupt():
    """SIGINT while the compiled kernel runs (20000 s of walking: > 10 s of kernel time) gives a
    KeyboardInterrupt that the caller's try/except catches, soon after the signal, and the
    process then exits normally (it used to die of a segmentation fault, exit 139)."""
    proc = _child(LONG_RUN)
    _wait_started(proc)
    rc, out, err, waited = _interrupt_and_collect(proc)
    assert "caught KeyboardInterrupt" in out, (out, err)
    assert rc == 0, err
    assert waited < REACT_S


def test_the_first_run_of_a_process_is_interruptible_too():
    """A process's first run loads the compiled kernel (numba's cache) before it starts: a SIGINT
    arriving after that still stops the run, soon after the signal."""
    proc = _child(LONG_RUN.replace("sw.simulate(t_end=0.1)", ""))
    _wait_started(proc)
    rc, out, err, waited = _interrupt_and_collect(proc)
    assert "caught KeyboardInterrupt" in out, (out, err)
    assert rc == 0, err
    assert waited < REACT_S


def test_sigint_runs_a_custom_handler_once_and_still_stops_the_run():
    """A SIGINT handler that only records the signal runs exactly once (the signal is
    re-delivered to it), and the cut-short run still ends in KeyboardInterrupt rather than
    returning a Trajectory of a run that did not reach t_end."""
    proc = _child("""
        import signal
        import spinewalk as sw
        calls = []
        signal.signal(signal.SIGINT, lambda signum, frame: calls.append(signum))
        sw.simulate(t_end=0.1)
        print("started", flush=True)
        try:
            sw.simulate(t_end=20000)
            print("finished", flush=True)
        except KeyboardInterrupt:
            print(f"caught KeyboardInterrupt after {len(calls)} handler call(s)", flush=True)
    """)
    _wait_started(proc)
    rc, out, err, waited = _interrupt_and_collect(proc)
    assert "caught KeyboardInterrupt after 1 handler call(s)" in out, (out, err)
    assert rc == 0, err


def test_ignored_sigint_leaves_the_run_alone():
    """In a process that ignores SIGINT (as a pool worker may), the signal, sent 1 s into a 6000 s
    run (> 2 s of kernel time), does not stop it: it reaches t_end walking."""
    proc = _child("""
        import signal
        import spinewalk as sw
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        sw.simulate(t_end=0.1)
        print("started", flush=True)
        tr = sw.simulate(t_end=6000, output_rate=0)
        print("finished", tr.outcome, tr.t_final, flush=True)
    """)
    _wait_started(proc)
    rc, out, err, _ = _interrupt_and_collect(proc, RUN_TO_END_S)
    assert rc == 0, err
    assert "finished walking 6000.0" in out, (out, err)


def test_sigint_while_a_worker_thread_runs_does_not_crash():
    """Python handles SIGINT in the main thread only: a run in another thread (12000 s, > 4 s of
    kernel time) goes on to its end (the kernel's poll answers False there), and the main thread
    gets the KeyboardInterrupt once the run returns the GIL. The worker itself says "started":
    while its kernel holds the GIL, the main thread cannot print."""
    proc = _child("""
        import threading
        import time
        import spinewalk as sw
        sw.simulate(t_end=0.1)
        result = {}

        def work():
            print("started", flush=True)
            result["tr"] = sw.simulate(t_end=12000, output_rate=0)

        worker = threading.Thread(target=work)
        # start() inside the try: it waits for the new thread to run, and on a loaded machine the
        # worker's kernel may take the GIL before that wait returns, so the signal can land there.
        # The thread runs either way. Not join(): a KeyboardInterrupt inside join() can leave it
        # returning early.
        try:
            worker.start()
            while worker.is_alive():
                time.sleep(0.05)
        except KeyboardInterrupt:
            print("main caught KeyboardInterrupt", flush=True)
        while worker.is_alive():
            time.sleep(0.05)
        print("worker", result["tr"].outcome, result["tr"].t_final, flush=True)
    """)
    _wait_started(proc)
    rc, out, err, _ = _interrupt_and_collect(proc, RUN_TO_END_S)
    assert rc == 0, (rc, out, err)
    assert "worker walking 12000.0" in out, (out, err)
    assert "main caught KeyboardInterrupt" in out, (out, err)


class _LoadRunsACallback:
    """A stand-in numba dispatcher, never called before: loading its code runs ``during_load``
    inside a callback from C, as llvmlite's object cache does while numba loads a kernel. Python
    prints an exception raised in such a callback and drops it."""

    def __init__(self, during_load):
        self.signatures: list = []
        self.loaded_for = None
        self.ran = False
        self._callback = ctypes.CFUNCTYPE(None)(during_load)
        real = numba.njit(self.py_func)  # numba's own typing of a call, never compiled here
        self.typeof_pyval, self.fold_argument_types = real.typeof_pyval, real.fold_argument_types

    @staticmethod
    def py_func(x, scale=2.0):
        return x * scale

    def compile(self, signature):
        self._callback()
        self.loaded_for = signature
        self.signatures.append(signature)

    def __call__(self, *args):
        self.ran = True
        return self.py_func(*args)


def test_a_sigint_dropped_while_the_code_loads_still_stops_the_run(monkeypatch):
    """A Ctrl-C landing in a callback from C while a kernel's code loads was printed there as an
    ignored exception and lost: the run then went to its end (a 20000 s CLI run, 70 s, ignored
    Ctrl-C). The load is a step of its own: a SIGINT during it raises KeyboardInterrupt before
    the run starts, printing nothing; the load is complete (the next call runs at once), and
    it was for the call's own signature (the omitted parameter as numba types it)."""
    from spinewalk._kernel.interrupt import call_deferring_sigint

    reported = []
    monkeypatch.setattr(sys, "unraisablehook", reported.append)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        kernel = _LoadRunsACallback(lambda: signal.raise_signal(signal.SIGINT))
        with pytest.raises(KeyboardInterrupt):
            call_deferring_sigint(kernel, 1.5)
        assert not kernel.ran and reported == []
        assert kernel.loaded_for == (numba.float64, numba.types.Omitted(2.0))
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        assert call_deferring_sigint(kernel, 1.5) == (3.0, 0) and kernel.ran
    finally:
        signal.signal(signal.SIGINT, previous)


def test_without_a_sigint_errors_in_the_load_are_reported_as_before(monkeypatch):
    """The load hides nothing that is not an interrupt: an error in a callback with no SIGINT
    reaches ``sys.unraisablehook`` and the run goes on."""
    from spinewalk._kernel.interrupt import call_deferring_sigint

    reported = []
    monkeypatch.setattr(sys, "unraisablehook", reported.append)

    def broken():
        raise ValueError("a callback's own error")

    kernel = _LoadRunsACallback(broken)
    assert call_deferring_sigint(kernel, 1.5) == (3.0, 0) and kernel.ran
    assert [type(r.exc_value) for r in reported] == [ValueError]


def test_cli_simulate_interrupted_exits_130_not_a_crash():
    """`spinewalk simulate --t-end 20000 --json` interrupted in its run exits with 130 (128 +
    SIGINT, typer's answer to KeyboardInterrupt), never a negative code or 139 (SIGSEGV)."""
    proc = _child("""
        import sys
        import spinewalk.simulate
        from spinewalk.cli import app
        print("started", flush=True)
        sys.argv = ["spinewalk", "simulate", "--t-end", "20000", "--json"]
        app()
    """)
    _wait_started(proc)
    rc, out, err, waited = _interrupt_and_collect(proc)
    assert rc >= 0 and rc != 139, (rc, err)
    assert rc == 130, (rc, err)
    assert waited < REACT_S


# ---- output that cannot fit --------------------------------------------------------------------


def test_output_estimate_counts_samples_and_events():
    """The estimate is linear: 8 bytes per float, 104 floats per time-series sample (time, up to
    15 states, 4 feet, W+; 31 observables and 52 Dataset columns) and 35 per event record."""
    assert simulate_module.output_bytes(1, 0) == 8 * 104
    assert simulate_module.output_bytes(0, 1) == 8 * 35
    assert simulate_module.output_bytes(1000, 10) == 1000 * 8 * 104 + 10 * 8 * 35


def test_a_run_too_big_for_memory_is_refused_before_it_starts(monkeypatch):
    """With 8 GiB available, a 1000 s run at 100 kHz (1e8 samples, ~78 GiB) is refused with a
    ParameterError naming the estimate and the limit (half of what is available)."""
    monkeypatch.setattr(simulate_module, "available_memory", lambda: 8 * 2 ** 30)
    t0 = time.monotonic()
    with pytest.raises(ParameterError) as info:
        sw.simulate(t_end=1000, output_rate=100000)
    assert time.monotonic() - t0 < 1.0  # refused up front, nothing allocated
    msg = str(info.value)
    assert "77.5 GiB" in msg and "limit of 4 GiB" in msg and "8 GiB available" in msg


def test_the_largest_allowed_run_at_the_highest_rate_is_refused_on_this_machine():
    """t_end = 1e5 s at 1e5 Hz is 1e10 samples, about 4 TiB: more than any machine's memory, so
    it is refused with the real available memory too."""
    with pytest.raises(ParameterError, match="lower output_rate"):
        sw.simulate(t_end=1e5, output_rate=1e5)


def test_a_small_run_is_not_checked_against_memory(monkeypatch):
    """Runs below 256 MiB of output do not read the available memory (it would cost every run of
    a sweep): a reader that fails proves it is not called."""
    def fail():
        raise AssertionError("available_memory read for a small run")

    monkeypatch.setattr(simulate_module, "available_memory", fail)
    assert sw.simulate(t_end=1, output_rate=100).t_final == 1.0
