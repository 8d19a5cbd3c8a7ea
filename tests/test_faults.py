"""Data kept safe under faults (docs/reliability.md): ``spinewalk sweep --store``, ``spinewalk mfpt
--store`` and ``spinewalk optimize`` killed with SIGKILL part-way keep every finished point, run
and trial, and the same command resumes to completion; a full disk while a store or a study is
written gives one line and leaves a store that opens (or none at all) and a study that keeps its
trials, and the same command resumes once there is room.

The commands run as a user runs them, in a process of their own (the console script), killed
with SIGKILL (kill -9: no handler runs, nothing is flushed). A full disk is made two ways: a
file-size limit (RLIMIT_FSIZE, with SIGXFSZ ignored, so that a write past it fails with EFBIG as
on a full file system) on a real process, and ENOSPC raised by zarr's file write after a number of
chunk files (to fail in the middle of the sweep, where the limit cannot reach: a chunk file is
smaller than the store's metadata).
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from spinewalk.cli import app
from spinewalk.studies import sweep as S

_SCRIPT = Path(sys.executable).with_name("spinewalk")
SPINEWALK = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "spinewalk.cli"]
START_TIMEOUT_S = 180.0  # a cold numba cache compiles the kernel first (~20 s, more when loaded)
GRID = {"alpha": [130.0, 135.0, 140.0, 145.0, 150.0, 155.0], "kappa": [0.6, 0.7, 0.8]}
GRID_ARGS = ["--grid", "alpha=130:155:5", "--grid", "kappa=0.6,0.7,0.8"]
BASE = {"t_end": 20.0}  # ~10 ms a point


def _run(args: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*SPINEWALK, *args], capture_output=True, text=True, timeout=300, **kw)


def _kill_when(proc: subprocess.Popen, ready, poll_s: float = 0.005) -> None:
    """SIGKILL ``proc``'s process group once ``ready()`` holds (it must still be running)."""
    deadline = time.monotonic() + START_TIMEOUT_S
    try:
        while proc.poll() is None and time.monotonic() < deadline and not ready():
            time.sleep(poll_s)
        assert proc.poll() is None, f"finished before it could be killed: {proc.communicate()}"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def _done_chunks(store: Path) -> int:
    done = store / "done" / "c"
    return sum(1 for p in done.rglob("*") if p.is_file() and not p.name.endswith(".partial")) \
        if done.exists() else 0


@pytest.fixture(scope="module")
def reference():
    """The grid computed point by point in this process (no store)."""
    return S.run_sweep(GRID, BASE, workers=1).load()


def _same_points(ds, reference, where) -> None:
    for name in S.SUMMARY_NAMES:
        np.testing.assert_array_equal(ds[name].values[where], reference[name].values[where],
                                      err_msg=name)


def test_a_killed_sweep_command_keeps_its_points_and_resumes(tmp_path, reference):
    """``spinewalk sweep --store`` killed with SIGKILL once at least 3 of its blocks (of 1 or 2
    points) are in the store: the store opens, each finished point equals the in-process
    reference, and the same command finishes the rest (computing exactly the pending points) to
    the reference."""
    store = tmp_path / "s.zarr"
    args = ["sweep", *GRID_ARGS, "--set", "t_end=20", "--store", str(store), "--workers", "1",
            "--chunk-size", "2", "--no-progress", "--json"]
    proc = subprocess.Popen([*SPINEWALK, *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    _kill_when(proc, lambda: _done_chunks(store) >= 3)
    partial = S.open_sweep(store).load()
    done = partial["done"].values.astype(bool)
    assert 3 <= done.sum() < done.size, "the kill came too late to test anything"
    _same_points(partial, reference, done)
    out = _run(args)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["resumed"] == done.sum() and report["computed_now"] == done.size - done.sum()
    final = S.open_sweep(store).load()
    assert final["done"].values.all()
    _same_points(final, reference, np.ones(done.shape, dtype=bool))


def _journal_trials(path: Path) -> dict[int, tuple]:
    """Trial number -> (state, params, values) of the journal's study."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(path)))
    try:
        study = optuna.load_study(study_name="spinewalk", storage=storage)
    except KeyError:
        return {}
    return {t.number: (t.state.name, json.dumps(t.params, sort_keys=True), t.values)
            for t in study.get_trials(deepcopy=False)}


def _complete(path: Path) -> int:
    try:
        return sum(t[0] == "COMPLETE" for t in _journal_trials(path).values())
    except Exception:  # noqa: BLE001 - the journal is being written: read it again later
        return 0


def test_a_killed_optimize_command_keeps_its_trials_and_resumes(tmp_path):
    """``spinewalk optimize`` on a journal file killed with SIGKILL after 3 complete trials:
    every complete trial is still in the journal, unchanged, after the same command has run
    again to the 12 trials asked, and none is left running or waiting. (SQLite storage:
    tests/test_optimize_storage.py.)"""
    journal = tmp_path / "study.log"
    args = ["optimize", "--param", "alpha=100:170", "--param", "kappa=0.3:0.9", "--set",
            "t_end=20", "--trials", "12", "--workers", "1", "--seed", "3", "--stale-after", "2",
            "--storage", f"journal:{journal}", "--no-progress", "--json"]
    proc = subprocess.Popen([*SPINEWALK, *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    _kill_when(proc, lambda: _complete(journal) >= 3, poll_s=0.05)  # (a read replays the log)
    before = {n: t for n, t in _journal_trials(journal).items() if t[0] == "COMPLETE"}
    assert 3 <= len(before) < 12, "the kill came too late to test anything"
    out = _run(args)
    assert out.returncode == 0, out.stderr
    after = _journal_trials(journal)
    for number, trial in before.items():
        assert after[number] == trial
    states = [t[0] for t in after.values()]
    assert states.count("COMPLETE") == 12
    assert "RUNNING" not in states and "WAITING" not in states
    assert json.loads(out.stdout)["n_trials"] == 12


MFPT_ARGS = ["mfpt", "--runs", "24", "--max-steps", "150", "--workers", "1", "--set",
             "terrain_sigma=0.04", "--no-progress", "--json"]  # 8 blocks of 3 runs, ~0.1 s a run


def test_a_killed_mfpt_command_keeps_its_runs_and_resumes(tmp_path):
    """``spinewalk mfpt --store`` (Monte Carlo runs on terrain_seed 0 .. 23, a sweep over it)
    killed with SIGKILL once at least 3 of its 8 blocks are in the store: the store opens, each
    finished run equals the same run computed in-process, and the same command resumes it without
    writing the finished blocks again, to the result of an uninterrupted run (every number but
    kernel_s, the seconds of the runs it made)."""
    from spinewalk.analysis.mfpt import mfpt, run_params
    from spinewalk.model.params import make_config

    store = tmp_path / "mc.zarr"
    args = [*MFPT_ARGS, "--store", str(store)]
    proc = subprocess.Popen([*SPINEWALK, *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    _kill_when(proc, lambda: _done_chunks(store) >= 3)
    partial = S.open_sweep(store).load()
    done = partial["done"].values.astype(bool)
    assert 3 <= done.sum() < done.size, "the kill came too late to test anything"
    seeds = list(range(24))
    reference = S.run_sweep({"terrain_seed": seeds},
                            run_params(make_config(terrain_sigma=0.04), 150), workers=1).load()
    _same_points(partial, reference, done)
    kept = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (store / "n_steps_front" / "c")
            .iterdir() if p.is_file()}
    assert len(kept) >= 3
    out = _run(args)
    assert out.returncode == 0, out.stderr
    resumed = json.loads(out.stdout)
    uninterrupted = mfpt(terrain_sigma=0.04, runs=24, max_steps=150, workers=1).to_dict()
    assert uninterrupted["failures"] > 0  # the estimate S / F and its interval are compared too
    resumed.pop("kernel_s"), uninterrupted.pop("kernel_s")
    assert resumed == json.loads(json.dumps(uninterrupted))
    final = S.open_sweep(store).load()
    assert final["done"].values.all()
    _same_points(final, reference, np.ones(done.shape, dtype=bool))
    for path, stamp in kept.items():  # finished blocks were not computed or written again
        assert (path.stat().st_ino, path.stat().st_mtime_ns) == stamp, path


# ---- a full disk --------------------------------------------------------------------------------

FSIZE_LIMIT = """
import resource, signal, sys
import spinewalk as sw
sw.simulate(t_end=0.1)  # the kernel compiled (its cache written) before the limit
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
from spinewalk.cli import main
sys.argv = ["spinewalk", *sys.argv[1:]]
main()
"""


def test_a_full_disk_while_making_the_store(tmp_path):
    """With files limited to 4 KiB (the store's metadata is larger), ``sweep --store`` fails
    with one line naming the file that could not be written and exit code 1; no store and no
    half-made one is left, and the same command, without the limit, makes the whole store."""
    store = tmp_path / "s.zarr"
    args = ["sweep", *GRID_ARGS, "--set", "t_end=20", "--store", str(store), "--workers", "1",
            "--no-progress", "--json"]
    out = subprocess.run([sys.executable, "-c", FSIZE_LIMIT.format(limit=4096), *args],
                         capture_output=True, text=True, timeout=300)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert out.returncode == 1, out.stderr
    assert len(lines) == 1 and lines[0].startswith("error: cannot write "), lines
    assert "File too large" in lines[0]
    assert not store.exists() and os.listdir(tmp_path) == []
    assert _run(args).returncode == 0
    assert S.open_sweep(store)["done"].values.all()


def test_a_full_disk_in_the_middle_of_a_sweep(tmp_path, monkeypatch, reference):
    """ENOSPC on the 70th chunk file (a block is ~30 chunk files: the third block half written):
    ``sweep --store``
    prints one line naming the file and what the store keeps, exit code 1; the store opens with
    the blocks finished before, equal to the reference, and the same command resumes it to the
    reference once the disk has room."""
    import zarr.storage._local as local

    store = tmp_path / "s.zarr"
    args = ["sweep", *GRID_ARGS, "--set", "t_end=20", "--store", str(store), "--workers", "1",
            "--chunk-size", "2", "--no-progress", "--json"]
    write = local._put
    count = {"chunks": 0}

    def full_disk(path, value, exclusive=False):
        if str(path).startswith(f"{store}/") and Path(path).parts[-3] == "c":  # VAR/c/i/j
            count["chunks"] += 1
            if count["chunks"] >= 70:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return write(path, value, exclusive)

    monkeypatch.setattr(local, "_put", full_disk)
    result = CliRunner().invoke(app, args)
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 1, result.output
    assert len(lines) == 1 and lines[0].startswith("error: cannot write "), lines
    assert "No space left on device" in lines[0] and "rerun the same command" in lines[0]
    monkeypatch.setattr(local, "_put", write)
    partial = S.open_sweep(store).load()
    done = partial["done"].values.astype(bool)
    assert 2 <= done.sum() <= 6 and f"keeps the {done.sum()} of 18 points" in lines[0]
    _same_points(partial, reference, done)
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["resumed"] == done.sum() and report["computed_now"] == 18 - done.sum()
    _same_points(S.open_sweep(store).load(), reference, np.ones(done.shape, dtype=bool))


def _sqlite_trials(db: Path) -> dict[int, tuple]:
    """Trial number -> (state, value) of every trial, read with plain sqlite3."""
    import sqlite3

    con = sqlite3.connect(db)
    try:
        rows = con.execute("SELECT t.number, t.state, v.value FROM trials t LEFT JOIN "
                           "trial_values v ON v.trial_id = t.trial_id").fetchall()
    finally:
        con.close()
    return {number: (state, value) for number, state, value in rows}


def test_a_full_disk_under_an_optimize_study(tmp_path):
    """With files limited to 200 KB (the SQLite study's write-ahead log outgrows it after a few
    trials), ``optimize`` stops with one line naming the storage and exit code 1; the same
    command without the limit keeps every trial completed before and completes the study."""
    db = tmp_path / "study.db"
    args = ["optimize", "--param", "alpha=100:170", "--set", "t_end=2", "--trials", "40",
            "--workers", "1", "--seed", "5", "--storage", f"sqlite:///{db}", "--no-progress",
            "--json"]
    out = subprocess.run([sys.executable, "-c", FSIZE_LIMIT.format(limit=200_000), *args],
                         capture_output=True, text=True, timeout=300)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert out.returncode == 1, out.stderr
    assert len(lines) == 1 and lines[0].startswith("error: cannot write the study in sqlite:///"
                                                   ), lines
    assert "rerun the same command" in lines[0]
    before = {n: t for n, t in _sqlite_trials(db).items() if t[0] == "COMPLETE"}
    assert 1 <= len(before) < 40, "the limit came too late to test anything"
    again = _run(args)
    assert again.returncode == 0, again.stderr
    after = _sqlite_trials(db)
    for number, trial in before.items():
        assert after[number] == trial
    assert [t[0] for t in after.values()].count("COMPLETE") == 40


def test_a_file_size_limit_is_what_the_tests_assume():
    """The mechanism the full-disk test relies on: under RLIMIT_FSIZE with SIGXFSZ ignored, a
    write past the limit fails with EFBIG (it does not kill the process)."""
    code = ("import errno, os, resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (1000, 1000))\n"
            "fd = os.open(sys.argv[1], os.O_WRONLY | os.O_CREAT)\n"
            "os.write(fd, b'x' * 1000)\n"
            "try:\n"
            "    os.write(fd, b'x')\n"
            "except OSError as e:\n"
            "    print(e.errno == errno.EFBIG)\n")
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run([sys.executable, "-c", code, os.path.join(d, "f")],
                             capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "True", (out.stdout, out.stderr)
