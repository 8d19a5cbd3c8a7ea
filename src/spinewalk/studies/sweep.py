"""Studies: the walker over a grid of parameters, resumable, parallel and distributed.

One entry point, :func:`run_sweep`, returns one xarray Dataset: a dimension per swept parameter
(its values are the coordinate) and every field of :meth:`Trajectory.summary` as a variable, the
outcome and its cause as categorical integer codes (CF ``flag_values`` / ``flag_meanings``, plus
the readable ``labels``; -1 is "pending", not computed yet). ``done`` marks the computed points.

How the work is cut: the grid is tiled into N-d blocks of about ``chunk_size`` points; a block is
the unit of work sent to a worker *and* one chunk of every array of the Zarr store, so a finished
block is written as whole chunk files. zarr's LocalStore writes each file to a temporary name and
renames it, so a file is either the old or the new one; the ``done`` chunk is written after the
data chunks. A store killed at any moment therefore stays readable, and a block counts as finished
only when its ``done`` chunk says so: resuming recomputes exactly the unfinished blocks. Workers
send results back to the driver, which alone writes (a distributed cluster needs no shared disk).

The store records what made it (grid, every other parameter, spinewalk's version, the outcome and
cause tables) and refuses to resume a different sweep.

Executors: the calling process (``workers=1``), local processes (``workers=N``, default all
cores; a dead worker costs only its block, which is retried), a Dask cluster (``scheduler=``
address, or ``dask_local=N`` for a LocalCluster).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import multiprocessing
import os
import re
import shutil
import sys
import time
import uuid
import warnings
from collections import deque
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import __version__
from ..model.params import (
    FIELDS,
    SECTIONS,
    Config,
    ParameterError,
    flatten_params,
    make_config,
    parse_value,
    read_toml,
)
from ..simulate import _CAUSES, Outcome, simulate

log = logging.getLogger(__name__)

STORE_FORMAT = 1  # layout version of the Zarr store written here
FINGERPRINT_ATTR = "spinewalk_sweep"
LAYOUT_ATTR = "spinewalk_store_layout"
MAX_CHUNK_POINTS = 256  # a block of ~256 runs is ~5 s of work at 40 s per run: retries stay cheap
MAX_TRIES = 3  # a block whose worker dies this often is given up (the rest of the sweep goes on)
MAX_POINTS = 10**9  # a grid this big is a typo, not a study
CONNECT_TIMEOUT = "15s"  # to reach a Dask scheduler: a busy one can take seconds to answer

# ---- categories ---------------------------------------------------------------------------------

#: Outcome codes: the walker's outcomes, then "invalid" (this point's parameters are rejected,
#: e.g. a >= kappa L when both are swept) and "error" (the run raised). -1 is pending.
OUTCOMES: tuple[str, ...] = tuple(o.value for o in Outcome) + ("invalid", "error")
INVALID, ERROR = OUTCOMES.index("invalid"), OUTCOMES.index("error")
#: Cause codes: every cause a run can report, then the sweep's own.
CAUSES: tuple[str, ...] = tuple(dict.fromkeys(_CAUSES.values())) + (
    "invalid parameters", "exception in the run", "other cause")
PENDING = -1


@dataclass(frozen=True)
class Variable:
    """One variable of a sweep's Dataset: a summary field, how it is stored, what it means."""

    name: str
    dtype: str
    fill: Any
    units: str
    description: str


_NONE_INT = "; -1 where undefined"
VARIABLES: tuple[Variable, ...] = (
    Variable("outcome", "i1", PENDING, "", "how the run ended (codes in flag_values, names in "
             "labels; -1 pending)"),
    Variable("cause", "i1", PENDING, "", "why the run ended (codes in flag_values, texts in "
             "labels; -1 pending)"),
    Variable("t_end_s", "f8", np.nan, "s", "time at which the run ended"),
    Variable("speed_mps", "f8", np.nan, "m/s", "walking speed over the last 10 front steps"),
    Variable("step_period_s", "f8", np.nan, "s", "front wheel's step period"),
    Variable("step_period_rear_s", "f8", np.nan, "s", "rear wheel's step period"),
    Variable("step_length_m", "f8", np.nan, "m", "front foot's advance per step"),
    Variable("phase_lag", "f8", np.nan, "1", "rear impact after front impact, in step periods"),
    Variable("gait_period", "i2", 0, "steps", "period of the gait in front steps; 0: none (not "
             "walking, or no period up to max_period: multi-period)"),
    Variable("n_steps_front", "i4", -1, "steps", "forward steps of the front wheel" + _NONE_INT),
    Variable("n_steps_rear", "i4", -1, "steps", "forward steps of the rear wheel" + _NONE_INT),
    Variable("energy_residual_rel", "f8", np.nan, "1", "(E(t)-E(0)+losses)/E(0): integrator check"),
    Variable("min_normal_force_N", "f8", np.nan, "N", "smallest stance normal force seen"),
    Variable("lift_off_time_s", "f8", np.nan, "s", "first negative normal force (NaN: none)"),
    Variable("impact_loss_J", "f8", np.nan, "J", "energy lost in impacts"),
    Variable("damping_loss_J", "f8", np.nan, "J", "energy dissipated in the cables"),
)
DONE = Variable("done", "bool", False, "", "the point has been computed")
SUMMARY_NAMES = tuple(v.name for v in VARIABLES)


class SweepError(RuntimeError):
    """Some blocks could not be computed (their worker kept dying); the rest is kept.

    ``dataset`` holds the partial result; rerunning the same sweep on its store retries them.
    """

    def __init__(self, message: str, dataset: xr.Dataset | None = None):
        super().__init__(message)
        self.dataset = dataset


# ---- grid specifications ------------------------------------------------------------------------

_FRACTION = re.compile(r"^[+-]?\d+/\d+$")


def _number(text: str, where: str) -> Fraction:
    """An exact number from '5', '0.1', '1e-3' or '1/15' (exact so that ranges count right)."""
    text = text.strip()
    try:
        value = Fraction(text)
    except (ValueError, ZeroDivisionError):
        raise ParameterError(f"{where}: '{text}' is not a number (a decimal or a fraction "
                             f"like 1/15)") from None
    return value


def _range(start: Fraction, stop: Fraction, step: Fraction, where: str) -> list:
    """start, start+step, ... up to and including stop (exact arithmetic, then floats)."""
    if step == 0:
        raise ParameterError(f"{where}: the step must not be 0")
    if (stop - start) * step < 0:
        raise ParameterError(f"{where}: a step of {step} never goes from {start} to {stop}")
    n = math.floor((stop - start) / step) + 1
    if n > MAX_POINTS:
        raise ParameterError(f"{where}: {n} values is too many")
    values = [start + i * step for i in range(n)]
    if all(v.denominator == 1 for v in (start, step)):
        return [int(v) for v in values]
    return [float(v) for v in values]


def _list_item(text: str, where: str) -> Any:
    text = text.strip()
    if not text:
        raise ParameterError(f"{where}: empty value in the list")
    if _FRACTION.match(text):
        return float(_number(text, where))
    return parse_value(text)


def parse_values(name: str, spec: str) -> list:
    """The values of one axis from ``start:stop:step`` (stop included) or ``v1,v2,...``.

    Numbers may be fractions (``kappa=1/15:14/15:1/15``); a single value is a one-point axis.
    """
    where = f"grid '{name}={spec}'"
    spec = spec.strip()
    if not spec:
        raise ParameterError(f"{where}: no values (expected start:stop:step or v1,v2,...)")
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ParameterError(f"{where}: a range is start:stop:step (stop included), "
                                 f"e.g. alpha=90:175:5")
        start, stop, step = (_number(p, where) for p in parts)
        return _range(start, stop, step, where)
    return [_list_item(item, where) for item in spec.split(",")]


def parse_grid_spec(text: str) -> tuple[str, list]:
    """``NAME=SPEC`` from the command line (``--grid alpha=90:175:5``, ``--grid k=200,500``)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f"malformed --grid '{text}': expected NAME=start:stop:step or "
                             f"NAME=v1,v2,..., e.g. --grid alpha=90:175:5")
    _check_name(name)
    return name, parse_values(name, spec)


def _check_name(name: str) -> None:
    if name not in FIELDS:
        raise ParameterError(f"unknown parameter '{name}' in the grid (known: "
                             f"{', '.join(FIELDS)})")


def _toml_axis(name: str, value: Any, where: str) -> list:
    """An axis from a TOML value: a list, a spec string, or a table {start, stop, step}."""
    if isinstance(value, str):
        return parse_values(name, value)
    if isinstance(value, list):
        return list(value)
    if isinstance(value, dict):
        keys = set(value)
        if keys == {"values"} and isinstance(value["values"], list):
            return list(value["values"])
        if keys == {"start", "stop", "step"}:
            nums = [value[k] for k in ("start", "stop", "step")]
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in nums):
                raise ParameterError(f"{where}: start, stop and step must be numbers")
            return _range(*(Fraction(v) if isinstance(v, int) else Fraction(repr(v))
                            for v in nums), where)
    raise ParameterError(f"{where}: an axis is a list, a string 'start:stop:step' or a table "
                         f"{{start = .., stop = .., step = ..}}")


def load_sweep_toml(path: str | Path) -> tuple[dict[str, list], dict[str, Any]]:
    """(grid, base) from a TOML file: a ``[grid]`` table of axes, and any parameters beside it
    (flat, or in [walker]/[spine]/[run] tables, as in a ``--config`` file)::

        [grid]
        alpha = "90:175:5"
        kappa = {start = 0.1, stop = 0.9, step = 0.1}
        k = [200, 500]
        [run]
        t_end = 40
    """
    path = Path(path)
    data = read_toml(path, "grid file")
    table = data.pop("grid", None)
    if not isinstance(table, dict) or not table:
        raise ParameterError(f"{path}: no [grid] table (e.g. [grid] alpha = \"90:175:5\")")
    grid = {}
    for name, value in table.items():
        _check_name(name)
        grid[name] = _toml_axis(name, value, f"{path}: grid '{name}'")
    base = flatten_params(data, path)
    return grid, base


# ---- what a sweep computes ----------------------------------------------------------------------


def _plain(value: Any) -> Any:
    """A Python scalar (JSON- and pydantic-ready) from a numpy one."""
    return value.item() if isinstance(value, np.generic) else value


@dataclass(frozen=True)
class Sweep:
    """The axes (swept parameter -> its values, in order) and every other parameter."""

    axes: dict[str, list]
    base: dict[str, Any]

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for v in self.axes.values())

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def fingerprint(self) -> dict[str, Any]:
        """What identifies this sweep in its store (JSON-ready)."""
        return {"format": STORE_FORMAT, "spinewalk_version": __version__,
                "grid": self.axes, "base": self.base,
                "outcomes": list(OUTCOMES), "causes": list(CAUSES)}

    def coords(self) -> dict[str, np.ndarray]:
        return {name: np.asarray(values) for name, values in self.axes.items()}

    def points(self, slices: tuple[slice, ...]) -> list[dict[str, Any]]:
        """The parameter overrides of every point in a block, in C order."""
        ranges = [self.axes[d][s] for d, s in zip(self.dims, slices)]
        mesh = np.stack(np.meshgrid(*[np.arange(len(r)) for r in ranges], indexing="ij"), -1)
        return [{d: ranges[j][i] for j, (d, i) in enumerate(zip(self.dims, idx))}
                for idx in mesh.reshape(-1, len(self.dims))]


def _coerced(config: Config, name: str) -> Any:
    return getattr(getattr(config, FIELDS[name]), name)


def make_sweep(grid: Mapping[str, Any], base: Mapping[str, Any] | None = None) -> Sweep:
    """Check a grid and its fixed parameters, as early and as clearly as possible.

    ``grid``: parameter -> values (a sequence, or a spec string ``"90:175:5"`` / ``"1,2"``).
    ``base``: every other parameter by MODEL.md name; a swept name in it is overridden by the
    grid. Sweeps keep summaries only, so ``output_rate`` defaults to 0 (no time series).
    Each value is checked against ``base``; a point that is invalid only in combination with
    another swept value (``a`` and ``kappa``) is run and recorded with outcome "invalid".
    """
    if not isinstance(grid, Mapping) or not grid:
        raise ParameterError("a sweep needs a grid: at least one parameter with its values, "
                             "e.g. {'alpha': [140, 150]} or --grid alpha=90:175:5")
    base = {"output_rate": 0.0, **dict(base or {})}
    for name in grid:
        base.pop(name, None)
    config = make_config(**base)
    axes: dict[str, list] = {}
    for name, values in grid.items():
        _check_name(name)
        if isinstance(values, str):
            values = parse_values(name, values)
        elif isinstance(values, (Mapping, bytes)) or not isinstance(values, (Sequence, np.ndarray,
                                                                              range)):
            raise ParameterError(f"grid '{name}': expected a sequence of values, got "
                                 f"{type(values).__name__}")
        values = [_plain(v) for v in np.asarray(values, dtype=object).reshape(-1)]
        if not values:
            raise ParameterError(f"grid '{name}' has no values")
        checked = []
        for v in values:
            if v is None or not isinstance(v, (int, float, str, bool)):
                raise ParameterError(f"grid '{name}': value {v!r} is not a number, a boolean or "
                                     f"a word")
            try:
                checked.append(_coerced(make_config(config, **{name: v}), name))
            except ParameterError as err:
                raise ParameterError(f"grid '{name}': {err}") from None
        if len(set(checked)) != len(checked):
            dup = next(v for v in checked if checked.count(v) > 1)
            raise ParameterError(f"grid '{name}' repeats the value {dup!r}")
        if len({type(v) for v in checked}) > 1:
            raise ParameterError(f"grid '{name}' mixes types: {checked!r}")
        axes[name] = checked
    size = math.prod(len(v) for v in axes.values())
    if size > MAX_POINTS:
        raise ParameterError(f"the grid has {size} points; more than {MAX_POINTS} is a mistake")
    fixed = {}
    for section in SECTIONS:
        for name, value in getattr(config, section).model_dump().items():
            if name not in axes:
                fixed[name] = value
    return Sweep(axes, fixed)


# ---- blocks: the unit of work and of storage ----------------------------------------------------


def default_chunk_size(n_points: int, n_workers: int) -> int:
    """About 8 blocks per worker (load balance), at most MAX_CHUNK_POINTS points each."""
    return int(min(MAX_CHUNK_POINTS, max(1, math.ceil(n_points / (8 * max(1, n_workers))))))


def block_shape(shape: tuple[int, ...], chunk_size: int) -> tuple[int, ...]:
    """An N-d block of at most ``chunk_size`` points, filled from the last dimension."""
    left = max(1, int(chunk_size))
    out = []
    for n in reversed(shape):
        c = max(1, min(n, left))
        out.append(c)
        left = max(1, left // c)
    return tuple(reversed(out))


@dataclass(frozen=True)
class Layout:
    """The grid's shape cut into blocks of ``chunks`` (edge blocks may be smaller)."""

    shape: tuple[int, ...]
    chunks: tuple[int, ...]

    @property
    def counts(self) -> tuple[int, ...]:
        return tuple(math.ceil(n / c) for n, c in zip(self.shape, self.chunks))

    @property
    def n_blocks(self) -> int:
        return math.prod(self.counts)

    def slices(self, block: int) -> tuple[slice, ...]:
        idx = np.unravel_index(block, self.counts)
        return tuple(slice(i * c, min((i + 1) * c, n))
                     for i, c, n in zip(idx, self.chunks, self.shape))

    def block_size(self, block: int) -> int:
        return math.prod(s.stop - s.start for s in self.slices(block))


# ---- the work: one block of points (runs in the workers) ----------------------------------------


def _encode(summary: dict[str, Any]) -> dict[str, Any]:
    row = {}
    for var in VARIABLES[2:]:
        value = summary.get(var.name)
        row[var.name] = var.fill if value is None else value
    row["outcome"] = OUTCOMES.index(summary["outcome"])
    cause = summary["cause"]
    row["cause"] = CAUSES.index(cause) if cause in CAUSES else CAUSES.index("other cause")
    return row


def _failed_row(outcome: int, cause: str) -> dict[str, Any]:
    row = {var.name: var.fill for var in VARIABLES}
    row["outcome"], row["cause"] = outcome, CAUSES.index(cause)
    return row


def run_block(base: dict[str, Any], points: list[dict[str, Any]], shape: tuple[int, ...]
              ) -> tuple[dict[str, np.ndarray], list[str]]:
    """Run every point of one block; the summaries as arrays of ``shape``, and error messages.

    A point whose parameters are rejected is recorded as "invalid"; one that raises, as "error"
    (its message returned), so that one bad point never costs its block.
    """
    config = make_config(**base)
    rows, errors = [], []
    for point in points:
        try:
            rows.append(_encode(simulate(config, **point).summary()))
        except ParameterError:
            rows.append(_failed_row(INVALID, "invalid parameters"))
        except Exception as err:  # noqa: BLE001 - recorded per point, reported by the driver
            rows.append(_failed_row(ERROR, "exception in the run"))
            errors.append(f"{point}: {type(err).__name__}: {err}")
    data = {var.name: np.array([r[var.name] for r in rows], dtype=var.dtype).reshape(shape)
            for var in VARIABLES}
    return data, errors


@dataclass(frozen=True)
class Task:
    block: int
    points: list[dict[str, Any]]
    shape: tuple[int, ...]


# ---- where results go: memory or a Zarr store ---------------------------------------------------


def _var_attrs(var: Variable) -> dict[str, Any]:
    attrs: dict[str, Any] = {"description": var.description}
    if var.units:
        attrs["units"] = var.units
    labels = {"outcome": OUTCOMES, "cause": CAUSES}.get(var.name)
    if labels is not None:
        attrs["flag_values"] = [PENDING, *range(len(labels))]
        attrs["flag_meanings"] = " ".join(re.sub(r"[^A-Za-z0-9]+", "_", t).strip("_")
                                          for t in ("pending", *labels))
        attrs["labels"] = ["pending", *labels]
    return attrs


def _coord_attrs(name: str) -> dict[str, Any]:
    info = SECTIONS[FIELDS[name]].model_fields[name]
    return {"description": info.description or name}


def _dataset_attrs(sweep: Sweep) -> dict[str, Any]:
    return {"title": "spinewalk sweep over " + " x ".join(sweep.dims),
            "spinewalk_version": __version__,
            FINGERPRINT_ATTR: json.dumps(sweep.fingerprint())}


class MemoryResult:
    """Results held in numpy arrays (a sweep without a store)."""

    def __init__(self, sweep: Sweep, layout: Layout):
        self.sweep, self.layout = sweep, layout
        self.data = {v.name: np.full(sweep.shape, v.fill, dtype=v.dtype)
                     for v in (*VARIABLES, DONE)}
        self._written: set[int] = set()

    def done_blocks(self) -> set[int]:
        return set()

    def write(self, block: int, data: dict[str, np.ndarray]) -> None:
        if block in self._written:  # by construction never: a block is written once
            raise RuntimeError(f"block {block} written twice")
        self._written.add(block)
        sl = self.layout.slices(block)
        for name, values in data.items():
            self.data[name][sl] = values
        self.data["done"][sl] = True

    def dataset(self) -> xr.Dataset:
        dims = self.sweep.dims
        ds = xr.Dataset({v.name: (dims, self.data[v.name], _var_attrs(v))
                         for v in (*VARIABLES, DONE)}, coords=self.sweep.coords())
        for name in dims:
            ds[name].attrs.update(_coord_attrs(name))
        ds.attrs.update(_dataset_attrs(self.sweep))
        return ds

    @contextlib.contextmanager
    def session(self):
        yield self


_ZARR_WARNINGS = ("ignore", r".*(Consolidated metadata|does not have a Zarr V3 specification).*")


@contextlib.contextmanager
def _quiet_zarr():
    """zarr warns that v3 consolidated metadata and fixed-width strings are not in the v3 spec
    yet; both are what xarray reads back, so the warning says nothing to a user here."""
    with warnings.catch_warnings():
        warnings.filterwarnings(_ZARR_WARNINGS[0], message=_ZARR_WARNINGS[1])
        yield


class ZarrResult:
    """A sweep's Zarr store: created atomically, written block by block, resumable."""

    LOCK = "spinewalk.lock"

    def __init__(self, path: Path, sweep: Sweep, layout: Layout):
        self.path, self.sweep, self.layout = path, sweep, layout
        self._group = None
        self._arrays: dict | None = None
        self._written: set[int] = set()

    # -- creation and opening

    @classmethod
    def open_or_create(cls, path: str | Path, sweep: Sweep, chunk_size: int) -> ZarrResult:
        path = Path(path)
        if path.exists() and not (path.is_dir() and not any(path.iterdir())):
            check_same_sweep(path, read_fingerprint(path), sweep)
            return cls(path, sweep, Layout(sweep.shape, tuple(read_layout(path)["chunks"])))
        layout = Layout(sweep.shape, block_shape(sweep.shape, chunk_size))
        cls._create(path, sweep, layout)
        return cls(path, sweep, layout)

    @staticmethod
    def _create(path: Path, sweep: Sweep, layout: Layout) -> None:
        """Write the empty store under a temporary name, then rename it into place, so that a
        store either does not exist or is complete (its metadata, coordinates, fingerprint)."""
        import zarr

        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.creating-{uuid.uuid4().hex[:8]}")
        try:
            attrs = {**_dataset_attrs(sweep), LAYOUT_ATTR: json.dumps(
                {"dims": list(sweep.dims), "chunks": list(layout.chunks)})}
            with _quiet_zarr():
                root = zarr.open_group(tmp, mode="w-", zarr_format=3, attributes=attrs)
                for name, values in sweep.coords().items():
                    arr = root.create_array(name, shape=values.shape, dtype=values.dtype,
                                            chunks=values.shape, dimension_names=(name,),
                                            attributes=_coord_attrs(name))
                    arr[:] = values
                for var in (*VARIABLES, DONE):
                    root.create_array(var.name, shape=sweep.shape, dtype=var.dtype,
                                      chunks=layout.chunks, fill_value=var.fill,
                                      dimension_names=sweep.dims, attributes=_var_attrs(var))
                zarr.consolidate_metadata(tmp)
            if path.exists():
                path.rmdir()  # the empty directory checked above
            os.rename(tmp, path)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)

    @contextlib.contextmanager
    def session(self):
        """Hold the store's lock while computing (a second driver on it is refused), and clear
        temporary files that a killed writer left behind."""
        import fcntl

        lock = open(self.path / self.LOCK, "a+")
        try:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ParameterError(f"store {self.path} is being written by another sweep "
                                     f"(its lock {self.LOCK} is held); wait for it or stop it"
                                     ) from None
            for leftover in self.path.rglob("*.partial"):
                leftover.unlink(missing_ok=True)
            yield self
        finally:
            lock.close()

    @property
    def group(self):
        import zarr

        if self._group is None:
            with _quiet_zarr():
                self._group = zarr.open_group(self.path, mode="r+", zarr_format=3)
        return self._group

    @property
    def arrays(self) -> dict:
        """The store's arrays by name, opened once (each lookup reads metadata)."""
        if self._arrays is None:
            with _quiet_zarr():
                self._arrays = {v.name: self.group[v.name] for v in (*VARIABLES, DONE)}
        return self._arrays

    # -- reading and writing

    def done_mask(self) -> np.ndarray:
        with _quiet_zarr():
            return np.asarray(self.arrays["done"][...], dtype=bool)

    def done_blocks(self) -> set[int]:
        done = self.done_mask()
        return {b for b in range(self.layout.n_blocks) if done[self.layout.slices(b)].all()}

    def write(self, block: int, data: dict[str, np.ndarray]) -> None:
        """The block's data chunks, then its ``done`` chunk (each file written atomically)."""
        if block in self._written:
            raise RuntimeError(f"block {block} written twice")
        self._written.add(block)
        sl = self.layout.slices(block)
        arrays = self.arrays
        with _quiet_zarr():
            for var in VARIABLES:
                arrays[var.name][sl] = data[var.name]
            arrays["done"][sl] = np.ones(data["outcome"].shape, dtype=bool)

    def dataset(self) -> xr.Dataset:
        return open_sweep(self.path)


def read_fingerprint(path: str | Path) -> dict[str, Any]:
    """What sweep made the store at ``path``; ParameterError if it is not a sweep store."""
    path = Path(path)
    meta = path / "zarr.json"
    if not path.is_dir() or not meta.is_file():
        raise ParameterError(f"{path} exists and is not a spinewalk sweep store (no zarr.json); "
                             f"choose another --store path")
    try:
        attrs = json.loads(meta.read_text()).get("attributes", {})
        return json.loads(attrs[FINGERPRINT_ATTR])
    except (KeyError, ValueError, TypeError):
        raise ParameterError(f"{path} is a Zarr store but not one made by spinewalk sweep "
                             f"(no '{FINGERPRINT_ATTR}' record); choose another --store path"
                             ) from None


def read_layout(path: str | Path) -> dict[str, Any]:
    """The dims and chunk shape of a sweep store (written with it, never changed)."""
    attrs = json.loads((Path(path) / "zarr.json").read_text()).get("attributes", {})
    return json.loads(attrs[LAYOUT_ATTR])


def _describe_axis(values: list) -> str:
    if len(values) <= 6:
        return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values) + "]"
    return f"[{values[0]!r} .. {values[-1]!r}, {len(values)} values]"


def check_same_sweep(path: Path, found: dict[str, Any], sweep: Sweep) -> None:
    """Refuse to resume a store with a different sweep, naming every difference."""
    want = sweep.fingerprint()
    diffs = []
    if found.get("format") != STORE_FORMAT:
        diffs.append(f"store format {found.get('format')} (this spinewalk writes {STORE_FORMAT})")
    if found.get("spinewalk_version") != want["spinewalk_version"]:
        diffs.append(f"made by spinewalk {found.get('spinewalk_version')}, this is "
                     f"{want['spinewalk_version']}")
    old_grid, new_grid = found.get("grid", {}), want["grid"]
    if list(old_grid) != list(new_grid):
        diffs.append(f"swept parameters {list(old_grid)} in the store, {list(new_grid)} asked")
    else:
        for name in new_grid:
            if old_grid[name] != new_grid[name]:
                diffs.append(f"grid '{name}': store {_describe_axis(old_grid[name])}, asked "
                             f"{_describe_axis(new_grid[name])}")
    old_base = found.get("base", {})
    for name in sorted(set(old_base) | set(want["base"])):
        a, b = old_base.get(name, "unset"), want["base"].get(name, "unset")
        if a != b:
            diffs.append(f"'{name}': store {a!r}, asked {b!r}")
    for key in ("outcomes", "causes"):
        if found.get(key) != want[key]:
            diffs.append(f"its table of {key} differs from this spinewalk's")
    if diffs:
        raise ParameterError(f"store {path} was made by a different sweep; nothing was changed. "
                             f"Differences: " + "; ".join(diffs)
                             + ". Use another --store path, or resume it with its own "
                               "parameters (spinewalk sweep --store PATH alone).")


def sweep_of_store(path: str | Path) -> Sweep:
    """The sweep recorded in a store (to resume it with nothing but its path)."""
    found = read_fingerprint(path)
    return Sweep({k: list(v) for k, v in found["grid"].items()}, dict(found["base"]))


def open_sweep(path: str | Path) -> xr.Dataset:
    """A sweep's store as a Dataset (lazily read; pending points have outcome -1, done False)."""
    read_fingerprint(path)
    with _quiet_zarr():
        ds = xr.open_zarr(path, chunks=None, consolidated=True)
    ds = ds[[*SUMMARY_NAMES, DONE.name]].transpose(*read_layout(path)["dims"])
    del ds.attrs[LAYOUT_ATTR]  # the store's business, not the result's
    return ds


# ---- executors ----------------------------------------------------------------------------------


@dataclass
class Stats:
    """What happened while computing: for the progress bar and the result's attrs."""

    total: int = 0
    skipped: int = 0
    computed: int = 0
    not_walking: int = 0
    errors: int = 0
    retries: int = 0
    worker_restarts: int = 0
    failed_blocks: list[int] = field(default_factory=list)


class InProcess:
    """Runs blocks one after the other in the calling process (``workers=1``)."""

    name = "in-process"

    def __init__(self, stats: Stats):
        self.stats = stats

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def results(self, base: dict, tasks: Iterator[Task]) -> Iterator[tuple[Task, tuple]]:
        for task in tasks:
            yield task, run_block(base, task.points, task.shape)


@contextlib.contextmanager
def _without_main():
    """Start worker processes without re-running the caller's ``__main__`` in them.

    spawn and forkserver children re-import the main module (so that functions defined there
    unpickle); workers here only ever run :func:`run_block` on plain values, so that import is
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


def _follow_driver(driver: int) -> None:
    """Worker initializer: exit when the driver process ends, however it ends.

    A pool's workers wait for work on a pipe whose write end they hold themselves, so a driver
    killed with SIGKILL would leave them (and the forkserver they keep alive) asleep forever. A
    daemon thread waits on the driver's pidfd (Linux), or polls it elsewhere, and exits the
    worker when it is gone; a block in progress is lost either way (its driver cannot store it).
    Ctrl-C reaches the whole process group: the driver handles it (and stops the workers), so
    workers ignore it instead of printing a traceback each.
    """
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        try:
            fd = os.pidfd_open(driver)
        except (AttributeError, OSError):
            fd = None
        if fd is not None:
            import select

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


def _mp_context():
    """forkserver where there is one: workers fork from a clean server that has imported
    spinewalk once (fast to start, and no threads of the driver - zarr's event loop, the progress
    bar - are forked); spawn elsewhere."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["spinewalk.studies.sweep", "spinewalk._warm"])
        return ctx
    return multiprocessing.get_context("spawn")


class LocalProcesses:
    """``n`` worker processes, each its own one-process pool.

    One pool per worker because a ProcessPoolExecutor whose worker dies breaks as a whole and
    fails every task in flight; with one pool per worker, only the dead worker's block (and the
    one queued behind it) go back to the queue, and only the running one is charged a try.
    """

    name = "local processes"
    DEPTH = 2  # blocks queued per worker, so it never waits for the driver between two

    def __init__(self, n: int, stats: Stats):
        self.n, self.stats = n, stats
        self.ctx = _mp_context()
        self.pools: list[ProcessPoolExecutor | None] = [None] * n

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for pool in self.pools:
            if pool is not None:
                pool.shutdown(wait=exc[0] is None, cancel_futures=True)
        return False

    def _pool(self, slot: int) -> ProcessPoolExecutor:
        if self.pools[slot] is None:
            self.pools[slot] = ProcessPoolExecutor(max_workers=1, mp_context=self.ctx,
                                                   initializer=_follow_driver,
                                                   initargs=(os.getpid(),))
        return self.pools[slot]

    def results(self, base: dict, tasks: Iterator[Task]) -> Iterator[tuple[Task, tuple]]:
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
            # Round-robin, one level of depth at a time: with few blocks, every worker gets one.
            for depth, slot in ((d, s) for d in range(1, self.DEPTH + 1) for s in range(self.n)):
                if not exhausted and len(queued[slot]) < depth:
                    task = next_task()
                    if task is None:
                        exhausted = True
                        break
                    try:
                        with _without_main():  # the pool starts its process on first submit
                            fut = self._pool(slot).submit(run_block, base, task.points,
                                                          task.shape)
                    except BrokenProcessPool:  # it died before its futures said so
                        queue.appendleft(task)
                        self._restart(slot, queued, owner, queue, tries)
                        break
                    queued[slot].append(fut)
                    owner[fut] = (slot, task)
            if not owner:
                if queue or not exhausted:
                    continue  # a pool broke at submit: its blocks are queued again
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
        """The slot's worker died: its running block is charged a try, and it and the block
        queued behind it go back to the front of the queue (or the block is given up)."""
        lost = [owner.pop(f)[1] for f in queued[slot]]
        queued[slot].clear()
        pool, self.pools[slot] = self.pools[slot], None
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        self.stats.worker_restarts += 1
        if not lost:
            return  # it died idle: nothing to redo
        running = lost[0]
        tries[running.block] = tries.get(running.block, 0) + 1
        self.stats.retries += 1
        for task in reversed(lost):
            if task is running and tries[task.block] >= MAX_TRIES:
                log.warning("block %d: its worker died %d times; giving it up", task.block,
                            MAX_TRIES)
                self.stats.failed_blocks.append(task.block)
                continue
            queue.appendleft(task)


class DaskCluster:
    """Blocks as tasks on a Dask distributed cluster: an existing one (``scheduler`` address)
    or a LocalCluster of ``n_local`` single-threaded worker processes started here.

    The scheduler reschedules a dead worker's task itself; a block that kills workers
    ``distributed.scheduler.allowed-failures`` times comes back as KilledWorker and is given up.
    """

    name = "dask"

    def __init__(self, stats: Stats, scheduler: str | None = None, n_local: int | None = None):
        self.stats, self.scheduler, self.n_local = stats, scheduler, n_local
        self.client = self.cluster = None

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
            # a second cluster on the machine then fights over).
            with _without_main():
                self.cluster = LocalCluster(n_workers=self.n_local, threads_per_worker=1,
                                            processes=True, dashboard_address=":0",
                                            silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        return self

    def _check_workers(self) -> None:
        """Workers of a cluster started elsewhere must run this spinewalk, or their results
        would not be this sweep's."""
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

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        return False

    def results(self, base: dict, tasks: Iterator[Task]) -> Iterator[tuple[Task, tuple]]:
        from distributed import KilledWorker, as_completed

        threads = max(1, sum(self.client.nthreads().values()))
        window = 2 * threads
        run = uuid.uuid4().hex[:8]
        owner = {}
        pending = as_completed()

        def submit(task: Task) -> None:
            fut = self.client.submit(run_block, base, task.points, task.shape,
                                     key=f"spinewalk-block-{task.block}-{run}", pure=False)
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
                log.warning("block %d kept killing its Dask workers; giving it up", task.block)
                self.stats.failed_blocks.append(task.block)
                result = None
            fut.release()
            if result is not None:
                yield task, result
            nxt = next(tasks, None)
            if nxt is not None:
                submit(nxt)


def _worker_version() -> str:
    """Runs on each Dask worker: the spinewalk it imports."""
    from spinewalk import __version__ as version

    return version


def choose_executor(stats: Stats, workers: int | None, scheduler: str | None,
                    dask_local: int | None):
    chosen = [n for n, v in (("workers", workers), ("scheduler", scheduler),
                             ("dask_local", dask_local)) if v is not None]
    if len(chosen) > 1:
        raise ParameterError(f"choose one executor: {' and '.join(chosen)} were both given "
                             f"(--workers, --scheduler and --dask-local exclude each other)")
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ParameterError("--scheduler needs an address, e.g. tcp://10.0.0.5:8786")
        return DaskCluster(stats, scheduler=scheduler)
    if dask_local is not None:
        if not isinstance(dask_local, int) or dask_local < 1:
            raise ParameterError(f"--dask-local needs a number of workers >= 1, got {dask_local}")
        return DaskCluster(stats, n_local=dask_local)
    n = (os.cpu_count() or 1) if workers is None else workers
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ParameterError(f"--workers needs a number >= 1, got {workers!r}")
    return InProcess(stats) if n == 1 else LocalProcesses(n, stats)


def n_workers_hint(workers: int | None, dask_local: int | None) -> int:
    return dask_local or workers or os.cpu_count() or 1


# ---- progress -----------------------------------------------------------------------------------


@contextlib.contextmanager
def _progress_bar(enabled: bool, stats: Stats, label: str):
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
        task = bar.add_task(label, total=stats.total, completed=stats.skipped, info="")

        def update() -> None:
            info = (f"{stats.not_walking} not walking, {stats.errors} errors, "
                    f"{stats.retries} retries")
            bar.update(task, completed=stats.skipped + stats.computed, info=info)

        yield update


# ---- the entry point ----------------------------------------------------------------------------


def run_sweep(grid: dict[str, Sequence], base: dict | None = None, *,
              store: str | Path | None = None, workers: int | None = None,
              scheduler: str | None = None, dask_local: int | None = None,
              chunk_size: int | None = None, progress: bool = False) -> xr.Dataset:
    """Simulate the walker at every point of ``grid`` and return the summaries as a Dataset.

    ``grid``: parameter -> values, e.g. ``{"alpha": range(90, 180, 5), "kappa": [0.5, 0.8]}``
    (or spec strings ``"90:175:5"``); ``base``: every other parameter (MODEL.md names).
    ``store``: a Zarr directory written as blocks finish; if it exists it is resumed (finished
    points are never recomputed) and must have been made by the same sweep.
    Executors (at most one): ``workers`` local processes (default: all cores; 1 runs in this
    process), ``scheduler`` address of a Dask cluster, ``dask_local`` workers of a LocalCluster.
    ``chunk_size``: points per block (default about 8 blocks per worker, at most 256).

    Returns the Dataset (lazily read from the store when there is one). Raises ParameterError for
    bad grids, parameters or stores, and SweepError when blocks had to be given up.
    """
    sweep = make_sweep(grid, base)
    stats = Stats(total=sweep.size)
    executor = choose_executor(stats, workers, scheduler, dask_local)
    if chunk_size is not None and (not isinstance(chunk_size, int) or chunk_size < 1):
        raise ParameterError(f"chunk_size must be a number of points >= 1, got {chunk_size!r}")
    size = chunk_size or default_chunk_size(sweep.size, n_workers_hint(workers, dask_local))
    if store is not None:
        result = ZarrResult.open_or_create(store, sweep, size)
    else:
        result = MemoryResult(sweep, Layout(sweep.shape, block_shape(sweep.shape, size)))
    t0 = time.perf_counter()
    with result.session():
        layout = result.layout
        finished = result.done_blocks()
        todo = [b for b in range(layout.n_blocks) if b not in finished]
        stats.skipped = sweep.size - sum(layout.block_size(b) for b in todo)
        tasks = (Task(b, sweep.points(layout.slices(b)),
                      tuple(int(s.stop - s.start) for s in layout.slices(b))) for b in todo)
        walking = OUTCOMES.index("walking")
        with _progress_bar(progress, stats, "sweep") as update:
            update()
            if todo:
                with executor:
                    for task, (data, errors) in executor.results(sweep.base, tasks):
                        result.write(task.block, data)
                        stats.computed += data["outcome"].size
                        stats.not_walking += int(np.sum(data["outcome"] != walking))
                        stats.errors += int(np.sum(data["outcome"] >= INVALID))
                        for message in errors:
                            log.warning("sweep point failed: %s", message)
                        update()
    ds = result.dataset()
    ds.attrs.update({"points_computed_now": stats.computed, "points_resumed": stats.skipped,
                     "chunk_retries": stats.retries, "worker_restarts": stats.worker_restarts,
                     "executor": executor.name,
                     "wall_time_s": time.perf_counter() - t0})
    if stats.failed_blocks:
        n = sum(layout.block_size(b) for b in stats.failed_blocks)
        where = f"; the store {store} keeps every finished point, run the sweep again to " \
                f"retry them" if store is not None else ""
        raise SweepError(f"{len(stats.failed_blocks)} blocks ({n} points) were given up after "
                         f"their workers died {MAX_TRIES} times{where}", ds)
    return ds


def resume_sweep(store: str | Path, **options: Any) -> xr.Dataset:
    """Resume (or just open, if finished) a store with the sweep recorded in it."""
    sweep = sweep_of_store(store)
    return run_sweep(sweep.axes, sweep.base, store=store, **options)


# ---- reading results ----------------------------------------------------------------------------


def labels(var: xr.DataArray) -> xr.DataArray:
    """Decode a categorical variable (``outcome``, ``cause``) to its texts."""
    names = np.asarray(var.attrs["labels"], dtype=object)
    codes = np.asarray(var.values, dtype=int)
    return xr.DataArray(names[codes + 1], dims=var.dims, coords=var.coords, name=var.name)


def pending_points(ds: xr.Dataset) -> int:
    return int((~ds["done"].values.astype(bool)).sum())


def export(ds_or_store: xr.Dataset | str | Path, path: str | Path) -> Path:
    """Write a finished sweep to netCDF (``.nc``) or CSV (``.csv``, one row per point, outcome
    and cause as texts). Refuses an unfinished one."""
    ds = ds_or_store if isinstance(ds_or_store, xr.Dataset) else open_sweep(ds_or_store)
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".nc", ".csv"):
        raise ParameterError(f"export to .nc (netCDF) or .csv, got '{path.name}'")
    left = pending_points(ds)
    if left:
        raise ParameterError(f"the sweep is not finished ({left} of {ds['done'].size} points "
                             f"pending); resume it first (spinewalk sweep --store PATH)")
    ds = ds.load()
    if suffix == ".nc":
        ds.to_netcdf(path, engine="netcdf4")
    else:
        table = ds.drop_vars(["outcome", "cause"]).assign(
            outcome=labels(ds["outcome"]), cause=labels(ds["cause"]))
        order = ["outcome", "cause"] + [n for n in SUMMARY_NAMES[2:]] + ["done"]
        table[order].to_dataframe().to_csv(path)
    return path


def best_point(ds: xr.Dataset, var: str = "speed_mps", fn: str = "max") -> dict[str, Any] | None:
    """Coordinates and value of the largest (``fn="max"``) or smallest finite ``var`` among
    walking points, or None."""
    walking = ds["outcome"] == OUTCOMES.index("walking")
    values = ds[var].where(walking)
    if not np.isfinite(values.values).any():
        return None
    flat = np.nanargmax(values.values) if fn == "max" else np.nanargmin(values.values)
    idx = np.unravel_index(flat, values.shape)
    point = {d: _plain(ds[d].values[i]) for d, i in zip(values.dims, idx)}
    point[var] = float(values.values[idx])
    return point


def outcome_counts(ds: xr.Dataset) -> dict[str, int]:
    codes, counts = np.unique(np.asarray(ds["outcome"].values), return_counts=True)
    names = ["pending", *OUTCOMES]
    return {names[c + 1]: int(n) for c, n in zip(codes, counts)}


__all__ = ["CAUSES", "OUTCOMES", "Sweep", "SweepError", "best_point", "export", "labels",
           "load_sweep_toml", "make_sweep", "open_sweep", "outcome_counts", "parse_grid_spec",
           "parse_values", "resume_sweep", "run_block", "run_sweep"]
