"""Ctrl-C on a real ``spinewalk`` process: one line on stderr, exit code 130, no traceback.

A terminal's Ctrl-C sends SIGINT to the whole foreground process group (the command and any
worker processes it started); the tests do the same with ``os.killpg`` on a child started in a
session of its own, once the child has used enough CPU time to be past its imports and into the
command's work. 130 = 128 + SIGINT is what a POSIX shell reports for a program stopped by Ctrl-C.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

WORKING_CPU_S = 3.5  # the CLI imports in ~1 s of CPU and a command's own imports in ~1 s more
START_TIMEOUT_S = 120.0
STOP_S = 20.0  # Ctrl-C to exit: workers stop, a run in the kernel is cut short (a 1e5 s run
# takes about a minute, so an uninterruptible kernel misses this by far)
# The installed console script where there is one (as a user runs it), else the module.
_SCRIPT = Path(sys.executable).with_name("spinewalk")
SPINEWALK = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "spinewalk.cli"]
pytestmark = pytest.mark.slow


def _cpu_seconds(pgid: int) -> float:
    """User + system CPU time of the processes of a process group (from /proc/PID/stat)."""
    ticks = 0
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # the process ended meanwhile
            continue
        if int(fields[2]) == pgid:  # state, ppid, pgrp, ...; utime and stime are fields 11, 12
            ticks += int(fields[11]) + int(fields[12])
    return ticks / os.sysconf("SC_CLK_TCK")


def interrupt(args: list[str], *, ready=None) -> tuple[int, list[str]]:
    """Start ``spinewalk ARGS``, wait until it works (CPU time, or ``ready()``), send SIGINT to
    its process group; its exit code and its non-empty stderr lines. Fails (TimeoutExpired) if
    it does not stop within STOP_S."""
    proc = subprocess.Popen([*SPINEWALK, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < START_TIMEOUT_S:
            if _cpu_seconds(proc.pid) > WORKING_CPU_S and (ready is None or ready()):
                break
            time.sleep(0.1)
        assert proc.poll() is None, f"finished before the interrupt: {proc.communicate()}"
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=STOP_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, [line for line in err.splitlines() if line.strip()]


def _check_one_line(code: int, lines: list[str], *words: str) -> None:
    assert code == 130, lines
    assert len(lines) == 1, lines
    assert lines[0].startswith("interrupted"), lines
    for word in words:
        assert word in lines[0], lines


def test_simulate_interrupt():
    """A 1e5 s run (about a minute) stops at once: one line, exit 130."""
    code, lines = interrupt(["simulate", "--t-end", "100000", "--set", "output_rate=0"])
    _check_one_line(code, lines, "nothing was saved")


def test_sweep_interrupt_keeps_the_store(tmp_path):
    """Ctrl-C in a sweep on local worker processes: the line names the store to resume."""
    store = tmp_path / "s.zarr"
    code, lines = interrupt(["sweep", "--grid", "alpha=90:175:1", "--grid", "kappa=1/10:9/10:1/10",
                             "--set", "t_end=20", "--store", str(store), "--workers", "2",
                             "--chunk-size", "4", "--no-progress"], ready=store.exists)
    _check_one_line(code, lines, str(store), "resume")


def test_reproduce_interrupt(tmp_path):
    """Today reproduce exits 130 without a word: the line says what is kept and how to go on."""
    out = tmp_path / "repro"
    code, lines = interrupt(["reproduce", "--quick", "--out", str(out), "--workers", "1",
                             "--no-progress"], ready=out.exists)
    _check_one_line(code, lines)
    assert "--force" in lines[0] or "nothing was saved" in lines[0]


def test_gait_interrupt():
    """The guess run of a gait search (1e5 s) is interrupted like a plain run."""
    code, lines = interrupt(["gait", "--t-end", "100000"])
    _check_one_line(code, lines, "nothing was saved")


def test_continue_interrupt():
    """Today a SystemError traceback: a long continuation with tiny steps, interrupted."""
    code, lines = interrupt(["continue", "phi", "--to", "0.02", "--set", "k=1000", "--ds",
                             "1e-4", "--ds-max", "1e-4", "--max-points", "5000"])
    _check_one_line(code, lines, "nothing was saved")


def test_basin_interrupt_in_worker_processes():
    """Today each worker prints a KeyboardInterrupt traceback: now the workers die quietly."""
    code, lines = interrupt(["basin", "--x", "dtheta_r=0.5:4:0.05", "--y", "dtheta_f=0.5:4:0.05",
                             "--t-end", "40", "--workers", "2"])
    _check_one_line(code, lines, "nothing was saved")


def test_basin_interrupt_in_process():
    """Today numba's SystemError ("returned a result with an exception set") and its traceback."""
    code, lines = interrupt(["basin", "--x", "dtheta_r=0.5:4:0.05", "--y", "dtheta_f=0.5:4:0.05",
                             "--t-end", "40"])
    _check_one_line(code, lines, "nothing was saved")


def test_modes_interrupt():
    """The resonance study's sweep, interrupted."""
    code, lines = interrupt(["modes", "--grid", "alpha=90:175:1", "--grid", "kappa=1/10:9/10:1/10",
                             "--workers", "1", "--json"])
    _check_one_line(code, lines, "nothing was saved")


def test_sweep_on_a_dask_local_cluster_interrupt(tmp_path):
    """On a Dask LocalCluster too (its nannies' worker processes get the terminal's SIGINT): the
    workers print nothing (they start with SIGINT ignored and the driver stops them), the driver
    prints its one line and exits 130; the store keeps what finished."""
    store = tmp_path / "d.zarr"
    code, lines = interrupt(["sweep", "--grid", "alpha=100:170:0.5", "--grid", "kappa=0.5,0.8",
                             "--dask-local", "2", "--store", str(store), "--no-progress"],
                            ready=lambda: store.exists())
    _check_one_line(code, lines, str(store))


_ORPHAN_COROUTINE = """
import os, signal, sys
import typer
from spinewalk.cli.common import interruptible

async def read_chunk():
    return 0

try:
    with interruptible("interrupted: nothing was saved"):
        pending = read_chunk()  # created, never scheduled: what zarr's sync wrapper leaves
        os.kill(os.getpid(), signal.SIGINT)
        signal.pause()
except typer.Exit as stop:  # what the typer app does with it
    sys.exit(stop.exit_code)
"""


def test_an_unawaited_coroutine_left_by_the_interrupt_prints_nothing():
    """CI once got two more stderr lines from ``reproduce``: the Ctrl-C landed inside zarr's
    synchronous wrapper, and the coroutine it had created was collected unawaited (Python's
    RuntimeWarning "coroutine ... was never awaited"). The interrupt's one line stays alone."""
    proc = subprocess.run([sys.executable, "-c", _ORPHAN_COROUTINE], capture_output=True,
                          text=True, timeout=60)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    _check_one_line(proc.returncode, lines, "nothing was saved")
