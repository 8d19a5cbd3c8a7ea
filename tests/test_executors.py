"""The executor layer (spinewalk.studies.executors) and Ctrl-C in sweeps, basins and the
resonance study: real child processes get SIGINT, as from a terminal, and must stop cleanly."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import psutil
import pytest

from spinewalk.studies import _processes as P
from spinewalk.studies import executors as E
from spinewalk.studies import sweep as S

# 40 s runs at the paper's defaults (~15 ms each): walking and collapsing points.
GRID = {"alpha": [130.0, 140.0, 150.0, 160.0], "kappa": [0.2, 0.4, 0.5, 0.6, 0.7, 0.8]}
# The paper's Fig. 4 grid (252 runs): long enough to interrupt twice, 0.3 s apart.
FIG4 = {"alpha": [90.0 + 5 * i for i in range(18)], "kappa": [i / 15 for i in range(1, 15)]}
STOP_S = 30  # a stopped child exits well within this even on a loaded machine (it hung forever)


@pytest.fixture(scope="module")
def reference():
    return S.run_sweep(GRID, workers=1)


# ---- the interface ------------------------------------------------------------------------------


@pytest.mark.parametrize("options", [{"workers": 1}, {"workers": 2}, {"dask_local": 1}])
def test_map_ordered_returns_every_result_in_order(options):
    """[2**i for i in range(12)] through each executor: results in task order, each once."""
    if "dask_local" in options:
        pytest.importorskip("distributed")
    seen = []
    out = E.map_ordered(pow, [(2, i) for i in range(12)], on_result=lambda t, r: seen.append(t.key),
                        **options)
    assert out == [2**i for i in range(12)]
    assert sorted(seen) == list(range(12))


def test_an_error_in_a_task_is_raised_in_the_caller():
    """An exception inside a task (divmod by zero) reaches the caller as itself, from worker processes
    and in-process alike; it is not turned into a result."""
    with pytest.raises(ZeroDivisionError):
        E.map_ordered(divmod, [(1, 1), (1, 0)], workers=2)
    with pytest.raises(ZeroDivisionError):
        E.map_ordered(divmod, [(1, 0)], workers=1)


def _interrupt_as_numba_does():
    """What numba's dispatcher raises when Ctrl-C arrives in compiled code."""
    try:
        raise KeyboardInterrupt
    except KeyboardInterrupt as err:
        raise SystemError("CPUDispatcher(<function simulate_kernel>) returned a result with an "
                          "exception set") from err


def test_a_wrapped_interrupt_is_an_interrupt_and_never_an_error_result(monkeypatch):
    """run_block records a failing run as "error", but an interrupt (plain, or as numba's
    SystemError) propagates as KeyboardInterrupt: no result is made of it."""
    assert E.is_interrupt(KeyboardInterrupt())
    assert not E.is_interrupt(SystemError("a real one"))
    points = [{"alpha": 150.0}]

    def fails(*a, **k):
        raise RuntimeError("a broken run")

    monkeypatch.setattr(S, "simulate", fails)
    data, errors = S.run_block({"t_end": 1.0}, points, (1,))
    assert data["outcome"][0] == S.ERROR and data["cause"][0] == S.CAUSE_ERROR
    assert "RuntimeError: a broken run" in errors[0]
    monkeypatch.setattr(S, "simulate", lambda *a, **k: _interrupt_as_numba_does())
    with pytest.raises(KeyboardInterrupt):
        S.run_block({"t_end": 1.0}, points, (1,))
    stored = []
    with pytest.raises(KeyboardInterrupt) as info:
        with E.InProcess() as ex:
            ex.map_blocks(S.run_block, [E.Task(0, ({"t_end": 1.0}, points, (1,)))],
                          lambda t, r: stored.append(r))
    assert stored == [] and type(info.value) is KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        with E.clean_interrupts():
            _interrupt_as_numba_does()


def _swallows_sigint(x):
    """A task that eats the interrupt it gets (as compiled code may) and returns anyway."""
    try:
        signal.raise_signal(signal.SIGINT)
    except BaseException:  # noqa: BLE001 - the point of this task
        pass
    return x


def test_an_interrupt_swallowed_by_the_task_still_stops_the_in_process_executor():
    """A task that swallows its SIGINT (as compiled code may) still stops the in-process executor with
    KeyboardInterrupt, no result is stored, and the default SIGINT handler is put back."""
    stored = []
    with pytest.raises(KeyboardInterrupt):
        with E.InProcess() as ex:
            ex.map_blocks(_swallows_sigint, [E.Task(0, (1,)), E.Task(1, (2,))],
                          lambda t, r: stored.append(r))
    assert stored == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back


# ---- Ctrl-C in real child processes -------------------------------------------------------------


def _done_blocks(store: Path) -> int:
    done = store / "done" / "c"
    return sum(1 for p in done.rglob("*") if p.is_file()) if done.exists() else 0


CHILD = """
import sys, time
{setup}
open(sys.argv[1], "w").close()
try:
    {call}
except KeyboardInterrupt:
    print("interrupted at", time.monotonic(), flush=True)
    sys.exit(130)
print("finished", flush=True)
"""


def _interrupt_child(tmp_path: Path, setup: str, call: str, ready, n_signals: int = 1,
                     gap_s: float = 0.3, wait_s: float = 0.0) -> dict:
    """Run ``call`` in a fresh Python (its own session, as a terminal's foreground job), send
    SIGINT to its whole process group once ``ready()`` (and ``wait_s`` more), ``n_signals``
    times ``gap_s`` apart, as Ctrl-C does; wait for it to end."""
    flag = tmp_path / "started"
    code = CHILD.format(setup=setup, call=call)
    proc = subprocess.Popen([sys.executable, "-c", code, str(flag)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None and not (
                flag.exists() and ready()):
            time.sleep(0.005)
        time.sleep(wait_s)
        assert proc.poll() is None, f"the child ended before the interrupt: {proc.communicate()}"
        helpers = psutil.Process(proc.pid).children(recursive=True)
        sent = time.monotonic()
        for i in range(n_signals):
            if i:
                time.sleep(gap_s)
            try:
                os.killpg(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass  # already gone
        out, err = proc.communicate(timeout=STOP_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    _, alive = psutil.wait_procs(helpers, timeout=10)
    return {"rc": proc.returncode, "out": out, "err": err, "sent": sent, "alive": alive}


def _stopped_cleanly(run: dict) -> None:
    """Raised a plain KeyboardInterrupt (the child caught it), no traceback printed anywhere,
    exit status 130 (the child's, or death by SIGINT, which a shell also shows as 130), and no
    process left behind."""
    assert "interrupted at" in run["out"], (run["out"], run["err"])
    assert run["rc"] in (130, -signal.SIGINT), run
    for words in ("Traceback", "SystemError", "Exception ignored", "KeyboardInterrupt"):
        assert words not in run["err"], run["err"]
    assert not run["alive"], f"processes left behind: {run['alive']}"


SWEEP_SETUP = "from spinewalk.studies.sweep import run_sweep"


def test_ctrl_c_in_an_in_process_sweep_stops_and_keeps_finished_blocks(tmp_path, reference):
    """workers=1: an interrupt inside the compiled kernel used to be stored as an "error" point
    and the sweep went on. Now it stops: the finished blocks are kept, exactly the others are
    pending, no point is an error, and resuming gives the uninterrupted result."""
    store = tmp_path / "s.zarr"
    run = _interrupt_child(tmp_path, SWEEP_SETUP,
                           f"run_sweep({GRID!r}, store={str(store)!r}, workers=1, chunk_size=1)",
                           lambda: _done_blocks(store) >= 3)
    _stopped_cleanly(run)
    partial = S.open_sweep(store).load()
    done = partial["done"].values
    assert 3 <= done.sum() < done.size
    assert not (partial["outcome"].values == S.ERROR).any()
    assert (partial["outcome"].values[~done] == S.PENDING).all()
    for name in S.SUMMARY_NAMES:
        np.testing.assert_array_equal(partial[name].values[done], reference[name].values[done])
    ds = S.resume_sweep(store, workers=1)
    assert ds.attrs["points_computed_now"] == int((~done).sum())
    for name in S.SUMMARY_NAMES:
        np.testing.assert_array_equal(ds[name].values, reference[name].values)


def test_a_second_ctrl_c_stops_a_multiprocess_sweep_at_once(tmp_path):
    """workers=2, two SIGINTs 0.3 s apart: this hung forever (the interpreter's exit joined the
    pool's thread, waiting on workers that ignore SIGINT). Now the first stops the workers at
    once and the sweep raises KeyboardInterrupt; the store stays readable and resumable."""
    store = tmp_path / "s.zarr"
    run = _interrupt_child(tmp_path, SWEEP_SETUP, f"run_sweep({FIG4!r}, store={str(store)!r}, "
                                                  f"workers=2)",
                           lambda: _done_blocks(store) >= 1, n_signals=2)
    _stopped_cleanly(run)
    caught = float(run["out"].split("interrupted at")[1].split()[0])
    assert caught - run["sent"] < 10.0  # the library stopped within seconds of the first
    partial = S.open_sweep(store).load()
    left = S.pending_points(partial)
    assert 0 < left < partial["done"].size
    assert not (partial["outcome"].values == S.ERROR).any()
    ds = S.resume_sweep(store, workers=2)
    assert ds.attrs["points_computed_now"] == left and S.pending_points(ds) == 0


def test_killing_a_pool_leaves_no_thread_for_the_interpreters_exit_to_wake():
    """At exit, CPython writes to the wake-up pipe of every pool thread still alive while that
    thread closes the pipe itself: a race that printed "Exception ignored ... Bad file
    descriptor" after a Ctrl-C on a slow machine. ``kill_pool`` must return only once the
    pool's manager thread has ended (the pool drops its reference to it on shutdown, so it must
    be taken first: without that, 8 of 10 pools here still had it running)."""
    ctx = P.mp_context()
    P.start_forkserver(ctx)
    for _ in range(5):
        with P.without_main():
            pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx)
            pool.submit(time.sleep, 60)
        deadline = time.monotonic() + 30
        while not pool._processes and time.monotonic() < deadline:
            time.sleep(0.01)
        manager = pool._executor_manager_thread
        assert manager is not None and manager.is_alive()
        P.kill_pool(pool)
        assert not manager.is_alive()


BASIN_SETUP = "import numpy as np\nfrom spinewalk.analysis.basins import basin"
BASIN_CALL = ("basin(x=('dtheta_r', np.linspace(0.5, 4, 15)), "
              "y=('dtheta_f', np.linspace(0.5, 4, 15)), workers={workers})")


@pytest.mark.parametrize("workers", [1, 2])
def test_ctrl_c_in_a_basin_raises_a_plain_keyboard_interrupt(tmp_path, workers):
    """basin printed a SystemError (in-process) or every worker's multiprocessing traceback."""
    run = _interrupt_child(tmp_path, BASIN_SETUP, BASIN_CALL.format(workers=workers),
                           lambda: True, wait_s=1.5)
    _stopped_cleanly(run)


def test_ctrl_c_in_the_resonance_study_raises_a_plain_keyboard_interrupt(tmp_path):
    """``modes --grid ... --workers 1``: the study's sweep stored the interrupt as an error."""
    run = _interrupt_child(tmp_path, "from spinewalk.analysis.modes import resonance_study",
                           f"resonance_study({FIG4['alpha']!r}, {FIG4['kappa']!r}, workers=1)",
                           lambda: True, wait_s=1.5)
    _stopped_cleanly(run)
