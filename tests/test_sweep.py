"""Sweeps: grid specs, the Dataset, the Zarr store (resume, kills, refusals), the executors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
import xarray as xr
from typer.testing import CliRunner

import spinewalk as sw
from spinewalk import _kernel as K
from spinewalk.cli import app
from spinewalk.model.params import ParameterError
from spinewalk.studies import executors as E
from spinewalk.studies import sweep as S

runner = CliRunner()
SHORT = {"t_end": 4.0}  # a few steps: enough to walk, fall or collapse; ~2 ms a run
# 40 s runs at the paper's defaults, on a grid that holds every outcome this model shows.
GRID = {"alpha": [140.0, 150.0, 165.0, 175.0], "kappa": [0.2, 0.6, 0.8]}


def data_equal(a: xr.Dataset, b: xr.Dataset) -> None:
    """Same points, same values, same categorical tables (run statistics aside)."""
    xr.testing.assert_identical(a[list(b.data_vars)].drop_attrs(deep=False),
                                b.drop_attrs(deep=False))
    assert a.attrs[S.FINGERPRINT_ATTR] == b.attrs[S.FINGERPRINT_ATTR]


# For the kill tests: 24 blocks of one 40 s run each, so a kill lands mid-sweep.
KILL_GRID = {"alpha": [130.0, 140.0, 150.0, 160.0], "kappa": [0.2, 0.4, 0.5, 0.6, 0.7, 0.8]}


@pytest.fixture(scope="module")
def reference():
    """The GRID sweep computed point by point in this process (no store)."""
    return S.run_sweep(GRID, workers=1)


@pytest.fixture(scope="module")
def kill_reference():
    return S.run_sweep(KILL_GRID, workers=1)


def blocks_done(store: Path) -> int:
    """Finished blocks of a store being written, from its done chunk files (a cheap poll)."""
    done = store / "done" / "c"
    return sum(1 for p in done.rglob("*") if p.is_file() and not p.name.endswith(".partial")) \
        if done.exists() else 0


# ---- grid specs ---------------------------------------------------------------------------------


def test_ranges_include_stop_and_count_exactly():
    """start:stop:step includes stop and counts exactly (fractions; no float drift drops the last
    value), descending too; lists and single values parse by the field's type."""
    assert S.parse_values("alpha", "90:175:5") == list(range(90, 180, 5))
    kappa = S.parse_values("kappa", "1/15:14/15:1/15")
    assert kappa == [i / 15 for i in range(1, 15)]  # the paper's d = 0.1..1.4 m over L = 1.5 m
    assert S.parse_values("d", "0.1:0.3:0.1") == [0.1, 0.2, 0.3]  # no float drift drops 0.3
    assert S.parse_values("x", "3:1:-1") == [3, 2, 1]
    assert S.parse_values("k", "200,500, 1000") == [200, 500, 1000]
    assert S.parse_values("cable", "linear,tension_only") == ["linear", "tension_only"]
    assert S.parse_values("alpha", "150") == [150]
    assert S.parse_grid_spec("kappa=1/3,2/3") == ("kappa", [1 / 3, 2 / 3])


@pytest.mark.parametrize("spec, words", [
    ("alpha", "expected NAME="), ("alpha=", "no values"), ("alpha=1:2", "start:stop:step"),
    ("alpha=1:5:0", "must not be 0"), ("alpha=5:1:1", "never goes"),
    ("alpha=a:b:c", "not a number"), ("alpha=1,,2", "empty value"),
    ("beta=1,2", "unknown parameter 'beta'"), ("alpha=1:2:3:4", "start:stop:step"),
])
def test_bad_grid_specs_say_what_is_wrong(spec, words):
    """Each malformed --grid spec is one ParameterError saying what is wrong with it."""
    with pytest.raises(ParameterError, match=words):
        S.parse_grid_spec(spec)


@pytest.mark.parametrize("grid, words", [
    ({}, "needs a grid"),
    ({"alpha": [90, 200]}, "grid 'alpha'.*less than 180"),
    ({"alpha": [90, 90.0]}, "repeats"),
    ({"alpha": []}, "no values"),
    ({"alpha": 150}, "sequence"),
    ({"kappa": [0.1]}, "lower cable point"),  # with base a = 0.5 > kappa L = 0.15
    ({"N": [8, 2]}, "grid 'N'"),
    ({"cable": ["linear", "rope"]}, "grid 'cable'"),
])
def test_bad_grids_are_refused_before_any_work(grid, words):
    """A grid value out of range, repeated, missing, not a sequence, or breaking the shape with the
    base (a = 0.5 m >= d = kappa L = 0.15 m) is refused before any run."""
    base = {"a": 0.5} if "kappa" in grid else None
    with pytest.raises(ParameterError, match=words):
        S.run_sweep(grid, base, workers=1)


def test_unknown_base_parameter_and_executor_conflicts():
    """An unknown base parameter, two executors at once, workers = 0 and chunk_size = 0 are refused."""
    with pytest.raises(ParameterError, match="unknown parameter 'stiffness'"):
        S.run_sweep({"alpha": [150]}, {"stiffness": 3}, workers=1)
    with pytest.raises(ParameterError, match="choose one executor"):
        S.run_sweep({"alpha": [150]}, workers=2, dask_local=2)
    with pytest.raises(ParameterError, match="workers"):
        S.run_sweep({"alpha": [150]}, workers=0)
    with pytest.raises(ParameterError, match="chunk_size"):
        S.run_sweep({"alpha": [150]}, workers=1, chunk_size=0)


def test_grid_toml(tmp_path):
    """A sweep TOML's [grid] takes range strings, start/stop/step tables and lists, the rest is the
    base; a scalar axis, no [grid] and a key in the wrong table are refused."""
    path = tmp_path / "grid.toml"
    path.write_text(textwrap.dedent("""
        k = 200
        [grid]
        alpha = "140:150:5"
        kappa = {start = 0.5, stop = 0.7, step = 0.1}
        N = [8, 10]
        [run]
        t_end = 4
    """))
    grid, base = S.load_sweep_toml(path)
    assert grid == {"alpha": [140, 145, 150], "kappa": [0.5, 0.6, 0.7], "N": [8, 10]}
    assert base == {"k": 200, "t_end": 4}
    path.write_text("[grid]\nalpha = 3\n")
    with pytest.raises(ParameterError, match="an axis is a list"):
        S.load_sweep_toml(path)
    path.write_text("t_end = 4\n")
    with pytest.raises(ParameterError, match=r"no \[grid\]"):
        S.load_sweep_toml(path)
    path.write_text("[grid]\nalpha = [140]\n[spine]\nt_end = 3\n")
    with pytest.raises(ParameterError, match="unknown parameter 't_end' in \\[spine\\]"):
        S.load_sweep_toml(path)


# ---- the Dataset --------------------------------------------------------------------------------


def test_every_point_is_its_own_simulate(reference):
    """Each cell equals, exactly, the summary of its own ``simulate`` call (runs are deterministic):
    outcome, cause, gait period and every measure; the grid has walking and collapsed points."""
    ds = reference
    assert ds["outcome"].dims == ("alpha", "kappa") and ds["outcome"].shape == (4, 3)
    assert ds["alpha"].values.tolist() == GRID["alpha"]
    assert set(S.SUMMARY_NAMES) <= set(ds.data_vars) and bool(ds["done"].all())
    outcomes = S.labels(ds["outcome"])
    for a in GRID["alpha"]:
        for k in GRID["kappa"]:
            s = sw.simulate(alpha=a, kappa=k, output_rate=0).summary()
            cell = ds.sel(alpha=a, kappa=k)
            assert outcomes.sel(alpha=a, kappa=k).item() == s["outcome"]
            assert S.labels(cell["cause"]).item() == s["cause"]
            assert int(cell["gait_period"]) == (s["gait_period"] or 0)
            for name in S.SUMMARY_NAMES[2:]:
                if name == "gait_period":
                    continue
                want = np.nan if s[name] is None else s[name]
                np.testing.assert_equal(cell[name].item(), want, err_msg=name)
    # The grid holds both walking and failing points, and the codes say which.
    assert {"walking", "collapsed"} <= set(outcomes.values.ravel())
    attrs = ds["outcome"].attrs
    assert attrs["labels"][0] == "pending" and attrs["flag_values"][0] == -1
    assert attrs["labels"][1:] == list(S.OUTCOMES)


def test_outcomes_and_causes_are_stored_as_the_kernels_codes(reference):
    """Each point's ``outcome`` and ``cause`` are the integer codes of its own run
    (``RawRun.outcome``, ``RawRun.cause``: the guard that ended it, -1 for t_end), decoded to
    the run's own words by the one table; the store's record holds codes, never texts."""
    assert reference["cause"].dtype.kind == "i" and reference["outcome"].dtype.kind == "i"
    for a in GRID["alpha"]:
        for k in GRID["kappa"]:
            traj = sw.simulate(alpha=a, kappa=k, output_rate=0)
            cell = reference.sel(alpha=a, kappa=k)
            assert int(cell["cause"]) == traj.raw.cause
            assert int(cell["outcome"]) == traj.raw.outcome
            assert S.OUTCOMES[int(cell["outcome"])] == traj.outcome.value
            assert S.cause_message(int(cell["cause"])) == traj.cause.message
    causes = set(np.unique(reference["cause"].values).tolist())
    assert -1 in causes  # walking to t_end
    assert causes & set(range(K.G_COLLAPSE, K.G_COLLAPSE + 4))  # the collapsed points' guards
    record = json.loads(reference.attrs[S.FINGERPRINT_ATTR])
    assert record["format"] == S.STORE_FORMAT == 4
    assert "causes" not in record and all(isinstance(c, int) for c in record["cause_codes"])


def test_invalid_combinations_are_recorded_not_raised():
    # a = 0.5 m is valid with kappa = 0.8 (d = 1.2 m) but not with kappa = 0.2 (d = 0.3 m).
    """A point with an invalid combination (a = 0.5 m with kappa = 0.2: d = 0.3 m) is recorded as
    invalid with NaN measures, and the rest of the grid runs."""
    ds = S.run_sweep({"a": [0.0, 0.5], "kappa": [0.2, 0.8]}, SHORT, workers=1)
    out = S.labels(ds["outcome"])
    assert out.sel(a=0.5, kappa=0.2).item() == "invalid"
    assert S.labels(ds["cause"]).sel(a=0.5, kappa=0.2).item() == "invalid parameters"
    assert np.isnan(ds["speed_mps"].sel(a=0.5, kappa=0.2))
    assert (out.sel(a=0.0) != "invalid").all() and out.sel(a=0.5, kappa=0.8).item() != "invalid"


def test_base_parameters_and_string_axes():
    """A text axis (cable) sweeps as text, base parameters apply at every point (t_end_s as simulate
    gives it), and the stored base leaves out the swept k."""
    ds = S.run_sweep({"cable": ["linear", "tension_only"], "k": [200.0, 500.0]},
                     {"t_end": 3.0, "alpha": 140}, workers=1)
    assert ds["cable"].values.tolist() == ["linear", "tension_only"]
    s = sw.simulate(cable="tension_only", k=200.0, t_end=3.0, alpha=140, output_rate=0).summary()
    assert ds["t_end_s"].sel(cable="tension_only", k=200.0).item() == s["t_end_s"]
    base = json.loads(ds.attrs[S.FINGERPRINT_ATTR])["base"]
    assert base["alpha"] == 140 and base["t_end"] == 3.0 and "k" not in base


def test_blocks_tile_the_grid_once():
    """The blocks of a 7 x 5 x 3 grid (at most 8 points each) cover every point exactly once."""
    layout = S.Layout((7, 5, 3), S.block_shape((7, 5, 3), 8))
    assert layout.chunks == (1, 2, 3)
    seen = np.zeros((7, 5, 3), int)
    for b in range(layout.n_blocks):
        seen[layout.slices(b)] += 1
    assert (seen == 1).all()


# ---- the store ----------------------------------------------------------------------------------


def test_store_equals_memory_and_resume_computes_nothing(tmp_path, reference):
    """A Zarr store written by 2 workers in blocks of 2 is identical to the in-memory sweep, also as
    plain xarray reads it; running or resuming it again computes nothing."""
    store = tmp_path / "s.zarr"
    ds = S.run_sweep(GRID, store=store, workers=2, chunk_size=2)
    assert ds.attrs["points_computed_now"] == 12 and ds.attrs["executor"] == "local processes"
    data_equal(ds.load(), reference)
    # Whatever xarray reads from the store directly is the same Dataset.
    data_equal(xr.open_zarr(store).load(), reference)
    again = S.run_sweep(GRID, store=store, workers=1)
    assert again.attrs["points_computed_now"] == 0 and again.attrs["points_resumed"] == 12
    data_equal(S.resume_sweep(store, workers=1).load(), reference)


def _snapshot(path: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(path)): (p.stat().st_mtime_ns, p.stat().st_size)
            for p in sorted(path.rglob("*")) if p.is_file() and p.name != S.ZarrResult.LOCK}


def test_a_store_of_another_sweep_is_refused_untouched(tmp_path):
    """A store of another grid, base or axes, a directory or file that is no store, and a foreign Zarr
    group are refused, naming the difference, and left as they were (mtimes and sizes)."""
    store = tmp_path / "s.zarr"
    S.run_sweep({"alpha": [140.0, 150.0]}, SHORT, store=store, workers=1)
    before = _snapshot(store)
    for grid, base, words in [
        ({"alpha": [140.0, 145.0]}, SHORT,
         r"grid 'alpha': store \[140, 150\], asked \[140, 145\]"),
        ({"alpha": [140.0, 150.0]}, {"t_end": 4.0, "k": 200}, "'k': store 500.0, asked 200"),
        ({"kappa": [0.5, 0.8]}, SHORT, "swept parameters"),
    ]:
        with pytest.raises(ParameterError, match=words):
            S.run_sweep(grid, base, store=store, workers=1)
    assert _snapshot(store) == before
    not_a_store = tmp_path / "other"
    not_a_store.mkdir()
    (not_a_store / "data.txt").write_text("mine")
    with pytest.raises(ParameterError, match="not a spinewalk sweep store"):
        S.run_sweep({"alpha": [150.0]}, SHORT, store=not_a_store, workers=1)
    assert (not_a_store / "data.txt").read_text() == "mine"
    a_file = tmp_path / "file.zarr"
    a_file.write_text("x")
    with pytest.raises(ParameterError, match="not a spinewalk sweep store"):
        S.run_sweep({"alpha": [150.0]}, SHORT, store=a_file, workers=1)
    # A Zarr store made by someone else is no sweep store either.
    import zarr

    zarr.open_group(tmp_path / "foreign.zarr", mode="w")
    with pytest.raises(ParameterError, match="not one made by spinewalk"):
        S.run_sweep({"alpha": [150.0]}, SHORT, store=tmp_path / "foreign.zarr", workers=1)


def _as_format_1(store: Path) -> None:
    """Rewrite a store's record as spinewalk format 1 wrote it: causes as indices into a table of
    texts (the fingerprint's "causes" list), no "cause_codes"."""
    meta = store / "zarr.json"
    doc = json.loads(meta.read_text())
    record = json.loads(doc["attributes"][S.FINGERPRINT_ATTR])
    texts = list(dict.fromkeys(S.CAUSES[c] for c in S.CAUSES if c > S.CAUSE_INVALID))
    record.update(format=1, causes=texts + ["invalid parameters", "exception in the run",
                                            "other cause"])
    del record["cause_codes"]
    doc["attributes"][S.FINGERPRINT_ATTR] = json.dumps(record)
    meta.write_text(json.dumps(doc))


def test_a_format_1_store_is_refused_with_how_to_recompute(tmp_path):
    """Its cause codes meant other things: every way in (resume, open, export, the CLI) refuses
    it, says how to recompute, and leaves it untouched."""
    store = tmp_path / "old.zarr"
    S.run_sweep({"alpha": [140.0, 150.0]}, SHORT, store=store, workers=1)
    _as_format_1(store)
    before = _snapshot(store)
    words = (r"store .*old.zarr was written by spinewalk format 1 \(causes as indices into a "
             r"table of texts\); this version reads format 4: delete it or use a new --store "
             r"path to recompute")
    with pytest.raises(ParameterError, match=words):
        S.run_sweep({"alpha": [140.0, 150.0]}, SHORT, store=store, workers=1)
    for call in (S.open_sweep, S.resume_sweep, S.sweep_of_store,
                 lambda path: S.export(path, tmp_path / "x.csv")):
        with pytest.raises(ParameterError, match=words):
            call(store)
    res = runner.invoke(app, ["sweep", "--store", str(store), "--workers", "1"])
    assert res.exit_code == 2 and "format 1" in res.output
    assert _snapshot(store) == before and not (tmp_path / "x.csv").exists()
    meta = store / "zarr.json"
    doc = json.loads(meta.read_text())
    record = json.loads(doc["attributes"][S.FINGERPRINT_ATTR])
    doc["attributes"][S.FINGERPRINT_ATTR] = json.dumps({**record, "format": 5})
    meta.write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match="newer spinewalk .format 5.*upgrade spinewalk"):
        S.open_sweep(store)


def test_a_format_2_store_is_refused(tmp_path):
    """A format-2 store has no actuator columns (actuator_work_J, cot, ...): resuming it would
    leave them unwritten, so it is refused with what it lacks and how to recompute."""
    store = tmp_path / "v2.zarr"
    S.run_sweep({"alpha": [150.0]}, SHORT, store=store, workers=1)
    meta = store / "zarr.json"
    doc = json.loads(meta.read_text())
    record = json.loads(doc["attributes"][S.FINGERPRINT_ATTR])
    doc["attributes"][S.FINGERPRINT_ATTR] = json.dumps({**record, "format": 2})
    meta.write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match=r"format 2 \(summaries without the actuator's work "
                                             r"and cost of transport\); this version reads "
                                             r"format 4"):
        S.open_sweep(store)


def test_a_store_in_use_is_refused(tmp_path):
    """A store held by another sweep's session (its lock) is refused."""
    store = tmp_path / "s.zarr"
    S.run_sweep({"alpha": [150.0]}, SHORT, store=store, workers=1)
    sweep = S.make_sweep({"alpha": [150.0]}, SHORT)
    with S.ZarrResult.open_or_create(store, sweep, 1).session():
        with pytest.raises(ParameterError, match="being written by another sweep"):
            S.run_sweep({"alpha": [150.0]}, SHORT, store=store, workers=1)


def test_a_torn_block_is_recomputed(tmp_path, reference):
    """A writer killed between a block's data and its done mark: the block is not done, its
    half-written data is readable, and resuming rewrites it; stray temporary files go."""
    store = tmp_path / "s.zarr"
    sweep = S.make_sweep(GRID)
    result = S.ZarrResult.open_or_create(store, sweep, 3)
    block = 1
    data, _ = S.run_block(sweep.base, sweep.points(result.layout.slices(block)),
                          (1, 3))
    for var in S.VARIABLES[:5]:  # part of the data, no done mark
        result.group[var.name][result.layout.slices(block)] = data[var.name]
    (store / "speed_mps" / "c" / "junk.partial").parent.mkdir(parents=True, exist_ok=True)
    (store / "speed_mps" / "c" / "junk.partial").write_bytes(b"\x00" * 7)
    partial = S.open_sweep(store).load()
    assert S.pending_points(partial) == 12
    with pytest.raises(ParameterError, match="not finished"):
        S.export(partial, tmp_path / "x.nc")
    ds = S.run_sweep(GRID, store=store, workers=1)
    assert ds.attrs["points_computed_now"] == 12
    assert not list(store.rglob("*.partial"))
    data_equal(ds.load(), reference)


def _worker_processes() -> list[psutil.Process]:
    """Sweep workers: processes forked by this process's forkserver."""
    me = os.getpid()
    out = []
    for p in psutil.Process(me).children(recursive=True):
        try:
            if p.ppid() != me and "forkserver" in " ".join(p.parent().cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


def _dask_worker_processes() -> list[psutil.Process]:
    """The LocalCluster's workers: spawned children of this process."""
    out = []
    for p in psutil.Process().children(recursive=True):
        try:
            if "spawn_main" in " ".join(p.cmdline()):
                out.append(p)
        except psutil.Error:
            pass
    return out


def _kill_a_busy_worker(store: Path, workers, killed: list) -> threading.Thread:
    """Start a thread that, once 2 blocks are in the store, SIGKILLs one worker from
    ``workers()`` that is on the CPU, i.e. inside a block (idle ones wait on a pipe)."""

    def killer():
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not killed:
            if blocks_done(store) >= 2:
                for worker in workers():
                    try:
                        if worker.status() == psutil.STATUS_RUNNING:
                            worker.send_signal(signal.SIGKILL)
                            killed.append(worker.pid)
                            break
                    except psutil.Error:
                        pass
            time.sleep(0.001)

    thread = threading.Thread(target=killer)
    thread.start()
    return thread


def test_a_killed_worker_costs_only_its_chunk(tmp_path, kill_reference):
    """SIGKILL of a busy worker restarts it and retries only its block: all 24 points are computed
    exactly once and equal the in-process reference."""
    store = tmp_path / "s.zarr"
    killed = []
    thread = _kill_a_busy_worker(store, _worker_processes, killed)
    ds = S.run_sweep(KILL_GRID, store=store, workers=2, chunk_size=3)  # 8 blocks of 3 runs
    thread.join()
    assert killed, "the sweep ended before a worker could be killed"
    assert ds.attrs["worker_restarts"] >= 1 and ds.attrs["chunk_retries"] >= 1
    assert ds.attrs["points_computed_now"] == 24  # each block written exactly once
    data_equal(ds.load(), kill_reference)


SCRIPT = """
import sys
from spinewalk.studies.sweep import run_sweep
run_sweep({grid!r}, store=sys.argv[1], workers=2, chunk_size=1)
"""


@pytest.mark.slow
def test_a_killed_sweep_resumes_to_the_same_result(tmp_path, kill_reference):
    """A SIGKILLed sweep leaves no processes and a readable store whose finished points already equal
    the reference; resuming computes only the pending ones and gives the reference exactly."""
    store = tmp_path / "s.zarr"
    proc = subprocess.Popen([sys.executable, "-c", SCRIPT.format(grid=KILL_GRID), str(store)])
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None and blocks_done(store) < 2:
            time.sleep(0.001)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        helpers = psutil.Process(proc.pid).children(recursive=True)  # forkserver, workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        # Its workers notice and exit: a killed sweep leaves no processes behind.
        _, alive = psutil.wait_procs(helpers, timeout=10)
        assert not alive, f"processes left behind: {alive}"
    finally:
        if proc.poll() is None:
            proc.kill()
    partial = S.open_sweep(store).load()  # readable after the kill
    left = S.pending_points(partial)
    assert 0 < left <= 24 - 2
    done = partial["done"].values
    # What the killed run finished is already the final answer.
    for name in S.SUMMARY_NAMES:
        np.testing.assert_array_equal(partial[name].values[done],
                                      kill_reference[name].values[done])
    ds = S.resume_sweep(store, workers=1)
    assert ds.attrs["points_computed_now"] == left and ds.attrs["points_resumed"] == 24 - left
    data_equal(ds.load(), kill_reference)


@pytest.mark.slow
def test_dask_local_cluster_equals_local_processes(reference):
    """The grid on a local Dask cluster and on local processes, with other block sizes, is identical to
    the in-process reference: the executor does not change a result."""
    pytest.importorskip("distributed")
    ds = S.run_sweep(GRID, dask_local=2, chunk_size=2)
    assert ds.attrs["executor"] == "dask"
    data_equal(ds, reference)
    local = S.run_sweep(GRID, workers=2, chunk_size=5)
    data_equal(local, reference)


@pytest.mark.slow
def test_an_existing_dask_cluster_by_its_address(tmp_path, reference):
    """A running Dask cluster given by its scheduler address (in Python and by --scheduler) computes
    the reference sweep and reports the dask executor."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        ds = S.run_sweep(GRID, scheduler=cluster.scheduler_address, chunk_size=4)
        data_equal(ds, reference)
        res = runner.invoke(app, ["sweep", "--grid", "alpha=140,150", "--set", "t_end=4",
                                  "--scheduler", cluster.scheduler_address, "--json"])
        assert res.exit_code == 0, res.output
        assert json.loads(res.stdout)["executor"] == "dask"


@pytest.mark.slow
def test_a_killed_dask_worker_costs_only_its_chunk(tmp_path, kill_reference):
    """SIGKILL of a busy Dask worker costs only its block: 24 points computed once, equal to the
    reference."""
    pytest.importorskip("distributed")
    store = tmp_path / "s.zarr"
    killed = []
    thread = _kill_a_busy_worker(store, _dask_worker_processes, killed)
    ds = S.run_sweep(KILL_GRID, store=store, dask_local=2, chunk_size=3)
    thread.join()
    assert killed, "the sweep ended before a worker could be killed"
    assert ds.attrs["points_computed_now"] == 24
    data_equal(ds.load(), kill_reference)


def test_unreachable_scheduler_is_a_clear_error(monkeypatch):
    """A scheduler that does not answer within the (1 s) timeout is a ParameterError saying so, not
    a hang."""
    pytest.importorskip("distributed")
    monkeypatch.setattr(E, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(ParameterError, match="cannot reach the Dask scheduler"):
        S.run_sweep({"alpha": [150.0]}, SHORT, scheduler="tcp://127.0.0.1:9")


def test_export_netcdf_and_csv(tmp_path, reference):
    """netCDF export holds the summary arrays and outcome labels exactly; CSV one row per point (12),
    axes first, outcomes as text, floats exactly; other suffixes are refused."""
    nc, csv = tmp_path / "s.nc", tmp_path / "s.csv"
    S.export(reference, nc)
    back = xr.open_dataset(nc).load()
    for name in S.SUMMARY_NAMES:
        np.testing.assert_array_equal(back[name].values, reference[name].values)
    assert list(back["outcome"].attrs["labels"]) == reference["outcome"].attrs["labels"]
    S.export(reference, csv)
    import pandas as pd

    table = pd.read_csv(csv)
    assert len(table) == 12 and list(table.columns[:4]) == ["alpha", "kappa", "outcome", "cause"]
    row = table[(table.alpha == 150.0) & (table.kappa == 0.8)].iloc[0]
    assert row.outcome == "walking"
    assert row.speed_mps == reference["speed_mps"].sel(alpha=150.0, kappa=0.8).item()
    with pytest.raises(ParameterError, match=".nc"):
        S.export(reference, tmp_path / "s.json")


# ---- command line -------------------------------------------------------------------------------


def test_cli_sweep_resume_and_export(tmp_path):
    """``sweep --store`` computes 4 points, resumes with 0 and exports its 2 x 2 grid to CSV with the
    stored speeds (rel 1e-9: allows for the CSV's decimal text); another base on the store exits 2."""
    store, csv = tmp_path / "s.zarr", tmp_path / "s.csv"
    args = ["sweep", "--grid", "alpha=140,150", "--grid", "kappa=0.6:0.8:0.2", "--set",
            "t_end=4", "--store", str(store), "--workers", "1", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    report = json.loads(res.stdout)
    assert report["points"] == 4 and report["computed_now"] == 4 and report["pending"] == 0
    res = runner.invoke(app, ["sweep", "--store", str(store), "--workers", "1", "--json",
                              "--export", str(csv)])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["computed_now"] == 0
    import pandas as pd

    # The exported table is the store's 2 x 2 grid, one row per point, with its speeds.
    table = pd.read_csv(csv)
    assert sorted(zip(table.alpha, table.kappa)) == [(140.0, 0.6), (140.0, 0.8), (150.0, 0.6),
                                                     (150.0, 0.8)]
    stored = S.open_sweep(store).load()
    for row in table.itertuples():
        want = stored["speed_mps"].sel(alpha=row.alpha, kappa=row.kappa).item()
        assert row.speed_mps == pytest.approx(want, rel=1e-9, nan_ok=True)
    res = runner.invoke(app, ["sweep", "--store", str(store), "--set", "k=200"])
    assert res.exit_code == 2 and "different sweep" in res.output


@pytest.mark.parametrize("args, words", [
    (["--grid", "alpha=1:2"], "start:stop:step"),
    (["--grid", "beta=1"], "unknown parameter 'beta'"),
    (["--grid", "alpha=140", "--grid", "alpha=150"], "given twice"),
    (["--grid", "alpha=140", "--export", "x.json"], "--export must end"),
    ([], "nothing to sweep"),
])
def test_cli_sweep_errors_exit_2(args, words):
    """Bad sweep command lines exit 2 with the problem in words."""
    res = runner.invoke(app, ["sweep", *args])
    assert res.exit_code == 2
    assert words in " ".join(res.output.split())


def test_cli_grid_file(tmp_path):
    """--grid-file reads the TOML grid: its one axis of 2 values is the sweep's dims."""
    path = tmp_path / "g.toml"
    path.write_text('[grid]\nalpha = [140, 150]\n[run]\nt_end = 3\n')
    res = runner.invoke(app, ["sweep", "--grid-file", str(path), "--workers", "1", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["dims"] == {"alpha": 2}
