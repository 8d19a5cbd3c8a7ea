"""Studies: the walker over a grid of parameters, resumable, parallel and distributed.

One entry point, :func:`run_sweep`, returns one xarray Dataset: a dimension per swept parameter
(its values are the coordinate) and every field of :meth:`Trajectory.summary` as a variable, the
outcome and the kernel's cause as integer codes (CF ``flag_values`` / ``flag_meanings``, decoded
by :func:`labels`; :mod:`.schema`). ``done`` marks the computed points.

The pieces: :mod:`.grid` (grid specs, TOML, the checked :class:`Sweep`), :mod:`.store` (blocks,
memory or a resumable Zarr store, export), :mod:`.executors` (in-process, local processes, Dask).
A block of the grid is one task of the executor and one chunk of the store; workers send results
back to the driver, which alone writes (a distributed cluster needs no shared disk). A finished
block is marked done after its data, so an interrupted or killed sweep keeps every finished block
and resuming recomputes exactly the others. Ctrl-C stops the sweep (the block in progress is not
stored) and raises KeyboardInterrupt.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from ..model.params import ParameterError, make_config
from ..simulate import simulate
from .executors import (
    CONNECT_TIMEOUT,
    MAX_TRIES,
    DaskCluster,
    Executor,
    InProcess,
    LocalProcesses,
    Task,
    choose_executor,
    map_ordered,
    n_workers_hint,
)
from .grid import MAX_POINTS, Sweep, load_sweep_toml, make_sweep, parse_grid_spec, parse_values, plain
from .interrupts import raise_if_interrupt
from .schema import (
    CAUSE_ERROR,
    CAUSE_INVALID,
    CAUSE_PENDING,
    CAUSES,
    DONE,
    ERROR,
    INVALID,
    MEASURES,
    OUTCOMES,
    PENDING,
    SUMMARY_NAMES,
    VARIABLES,
    WALKING,
    Variable,
    cause_message,
    labels,
)
from .store import (
    FINGERPRINT_ATTR,
    LAYOUT_ATTR,
    STORE_FORMAT,
    Layout,
    MemoryResult,
    ZarrResult,
    block_shape,
    check_same_sweep,
    export,
    fingerprint,
    open_sweep,
    pending_points,
    read_fingerprint,
    read_layout,
    sweep_of_store,
)

log = logging.getLogger(__name__)

MAX_CHUNK_POINTS = 256  # a block of ~256 runs is ~5 s of work at 40 s per run: retries stay cheap


class SweepError(RuntimeError):
    """Some blocks could not be computed (their worker kept dying); the rest is kept.

    ``dataset`` holds the partial result; rerunning the same sweep on its store retries them.
    """

    def __init__(self, message: str, dataset: xr.Dataset | None = None):
        super().__init__(message)
        self.dataset = dataset


def default_chunk_size(n_points: int, n_workers: int) -> int:
    """About 8 blocks per worker (load balance), at most MAX_CHUNK_POINTS points each."""
    return int(min(MAX_CHUNK_POINTS, max(1, math.ceil(n_points / (8 * max(1, n_workers))))))


# ---- the work: one block of points (runs in the workers) ----------------------------------------


def _row(traj) -> dict[str, Any]:
    """A point's stored values: the kernel's outcome and cause codes, then the measures."""
    summary = traj.summary()
    row = {var.name: var.fill if summary.get(var.name) is None else summary[var.name]
           for var in MEASURES}
    row["outcome"], row["cause"] = traj.raw.outcome, traj.raw.cause
    return row


def _failed_row(outcome: int, cause: int) -> dict[str, Any]:
    row = {var.name: var.fill for var in VARIABLES}
    row["outcome"], row["cause"] = outcome, cause
    return row


def run_block(base: dict[str, Any], points: list[dict[str, Any]], shape: tuple[int, ...]
              ) -> tuple[dict[str, np.ndarray], list[str]]:
    """Run every point of one block; the summaries as arrays of ``shape``, and error messages.

    A point whose parameters are rejected is recorded as "invalid"; one that raises, as "error"
    (its message returned), so that one bad point never costs its block. An interrupt is no
    error: it propagates as KeyboardInterrupt, and the block is not stored.
    """
    data, errors, _ = run_block_timed(base, points, shape)
    return data, errors


def run_block_timed(base: dict[str, Any], points: list[dict[str, Any]], shape: tuple[int, ...]
                    ) -> tuple[dict[str, np.ndarray], list[str], float]:
    """:func:`run_block`, and the seconds its runs took (their simulate() calls: the block's
    set-up and the workers' start-up excluded)."""
    config = make_config(**base)
    rows, errors = [], []
    seconds = 0.0
    for point in points:
        try:
            t0 = time.perf_counter()
            traj = simulate(config, **point)
            seconds += time.perf_counter() - t0
            rows.append(_row(traj))
        except ParameterError:
            rows.append(_failed_row(INVALID, CAUSE_INVALID))
        except Exception as err:  # noqa: BLE001 - recorded per point, reported by the driver
            raise_if_interrupt(err)
            rows.append(_failed_row(ERROR, CAUSE_ERROR))
            errors.append(f"{point}: {type(err).__name__}: {err}")
    data = {var.name: np.array([r[var.name] for r in rows], dtype=var.dtype).reshape(shape)
            for var in VARIABLES}
    return data, errors, seconds


# ---- progress -----------------------------------------------------------------------------------


@contextlib.contextmanager
def _progress_bar(enabled: bool, counts: dict[str, int], executor: Executor, label: str):
    """A rich progress bar on stderr (points done, not walking, errors, retries, ETA); a no-op
    when disabled or when stderr is not a terminal."""
    from rich.console import Console

    console = Console(stderr=True)
    if not enabled or not console.is_terminal:
        yield lambda: None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn("points  {task.fields[info]}"), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(label, total=counts["total"], completed=counts["skipped"], info="")

        def update() -> None:
            info = (f"{counts['not_walking']} not walking, {counts['errors']} errors, "
                    f"{executor.stats.retries} retries")
            bar.update(task, completed=counts["skipped"] + counts["computed"], info=info)

        yield update


# ---- the entry point ----------------------------------------------------------------------------


def run_sweep(grid: dict[str, Sequence], base: dict | None = None, *,
              store: str | Path | None = None, workers: int | None = None,
              scheduler: str | None = None, dask_local: int | None = None,
              chunk_size: int | None = None, progress: bool = False) -> xr.Dataset:
    """Simulate the walker at every point of ``grid`` and return the summaries as a Dataset.

    ``grid``: parameter -> values, e.g. ``{"alpha": range(90, 180, 5), "kappa": [0.5, 0.8]}``
    (or spec strings ``"90:175:5"``); ``base``: every other parameter (docs/model.md names).
    ``store``: a Zarr directory written as blocks finish; if it exists it is resumed (finished
    points are never recomputed) and must have been made by the same sweep.
    Executors (at most one): ``workers`` local processes (default: all cores; 1 runs in this
    process), ``scheduler`` address of a Dask cluster, ``dask_local`` workers of a LocalCluster.
    ``chunk_size``: points per block (default about 8 blocks per worker, at most 256).

    Returns the Dataset (lazily read from the store when there is one). Raises ParameterError for
    bad grids, parameters or stores, SweepError when blocks had to be given up, and
    KeyboardInterrupt on Ctrl-C (workers stopped; the store keeps every finished block).
    """
    sweep = make_sweep(grid, base)
    executor = choose_executor(workers, scheduler, dask_local)
    if chunk_size is not None and (not isinstance(chunk_size, int) or chunk_size < 1):
        raise ParameterError(f"chunk_size must be a number of points >= 1, got {chunk_size!r}")
    size = chunk_size or default_chunk_size(sweep.size, n_workers_hint(workers, dask_local))
    if store is not None:
        result = ZarrResult.open_or_create(store, sweep, size)
    else:
        result = MemoryResult(sweep, Layout(sweep.shape, block_shape(sweep.shape, size)))
    counts = {"total": sweep.size, "skipped": 0, "computed": 0, "not_walking": 0, "errors": 0,
              "kernel_s": 0.0}
    failed: list[int] = []
    t0 = time.perf_counter()
    with result.session():
        layout = result.layout
        finished = result.done_blocks()
        todo = [b for b in range(layout.n_blocks) if b not in finished]
        counts["skipped"] = sweep.size - sum(layout.block_size(b) for b in todo)

        def task(b: int) -> Task:
            sl = layout.slices(b)
            shape = tuple(int(s.stop - s.start) for s in sl)
            return Task(b, (sweep.base, sweep.points(sl), shape), math.prod(shape))

        with _progress_bar(progress, counts, executor, "sweep") as update:
            def store_block(t: Task, block: tuple[dict[str, np.ndarray], list[str], float]
                            ) -> None:
                data, errors, seconds = block
                result.write(t.key, data)
                counts["kernel_s"] += seconds
                counts["computed"] += data["outcome"].size
                counts["not_walking"] += int(np.sum(data["outcome"] != WALKING))
                counts["errors"] += int(np.sum(data["outcome"] >= INVALID))
                for message in errors:
                    log.warning("sweep point failed: %s", message)
                update()

            update()
            if todo:
                with executor:
                    failed = executor.map_blocks(run_block_timed, (task(b) for b in todo),
                                                 store_block)
    ds = result.dataset()
    ds.attrs.update({"points_computed_now": counts["computed"],
                     "points_resumed": counts["skipped"],
                     "chunk_retries": executor.stats.retries,
                     "worker_restarts": executor.stats.worker_restarts,
                     "executor": executor.name,
                     "wall_time_s": time.perf_counter() - t0,
                     "kernel_s": counts["kernel_s"]})
    if failed:
        n = sum(layout.block_size(b) for b in failed)
        where = f"; the store {store} keeps every finished point, run the sweep again to " \
                f"retry them" if store is not None else ""
        raise SweepError(f"{len(failed)} blocks ({n} points) were given up after "
                         f"their workers died {MAX_TRIES} times{where}", ds)
    return ds


def resume_sweep(store: str | Path, **options: Any) -> xr.Dataset:
    """Resume (or just open, if finished) a store with the sweep recorded in it."""
    sweep = sweep_of_store(store)
    return run_sweep(sweep.axes, sweep.base, store=store, **options)


# ---- reading results ----------------------------------------------------------------------------


def best_point(ds: xr.Dataset, var: str = "speed_mps", fn: str = "max") -> dict[str, Any] | None:
    """Coordinates and value of the largest (``fn="max"``) or smallest finite ``var`` among
    walking points, or None."""
    walking = ds["outcome"] == WALKING
    values = ds[var].where(walking)
    if not np.isfinite(values.values).any():
        return None
    flat = np.nanargmax(values.values) if fn == "max" else np.nanargmin(values.values)
    idx = np.unravel_index(flat, values.shape)
    point = {d: plain(ds[d].values[i]) for d, i in zip(values.dims, idx)}
    point[var] = float(values.values[idx])
    return point


def outcome_counts(ds: xr.Dataset) -> dict[str, int]:
    """How many points ended each way (``pending`` for those not computed yet)."""
    codes, counts = np.unique(np.asarray(ds["outcome"].values), return_counts=True)
    names = {PENDING: "pending", **dict(enumerate(OUTCOMES))}
    return {names.get(int(c), f"code {int(c)}"): int(n) for c, n in zip(codes, counts)}


__all__ = ["CAUSES", "CAUSE_ERROR", "CAUSE_INVALID", "CAUSE_PENDING", "CONNECT_TIMEOUT", "DONE",
           "ERROR", "FINGERPRINT_ATTR", "INVALID", "LAYOUT_ATTR", "MAX_POINTS", "MAX_TRIES",
           "OUTCOMES", "PENDING", "STORE_FORMAT", "SUMMARY_NAMES", "VARIABLES", "WALKING",
           "DaskCluster", "InProcess", "Layout", "LocalProcesses", "MemoryResult", "Sweep",
           "SweepError", "Task", "Variable", "ZarrResult", "best_point", "block_shape",
           "cause_message", "check_same_sweep", "choose_executor", "default_chunk_size",
           "export", "fingerprint", "labels", "load_sweep_toml", "make_sweep", "map_ordered",
           "open_sweep", "outcome_counts", "parse_grid_spec", "parse_values", "pending_points",
           "read_fingerprint", "read_layout", "resume_sweep", "run_block", "run_block_timed", "run_sweep",
           "sweep_of_store"]
