"""Where a sweep's results go: numpy arrays in memory, or a resumable Zarr store.

The grid is tiled into N-d blocks (:class:`Layout`); a block is the unit of work sent to a worker
*and* one chunk of every array of the store, so a finished block is written as whole chunk files.
zarr's LocalStore writes each file to a temporary name and renames it, so a file is either the old
or the new one; the ``done`` chunk is written after the data chunks. A store killed at any moment
therefore stays readable, and a block counts as finished only when its ``done`` chunk says so:
resuming recomputes exactly the unfinished blocks.

The store records what made it (its format, grid, every other parameter, spinewalk's version, the
outcome and cause codes) and refuses to resume a different sweep. Format 3 stores the kernel's
integer cause codes (:mod:`.schema`) and the summary with the actuator's work and cost of
transport; a format-2 store (no actuator fields) or format-1 store (causes as indices into a table
of English texts) is refused, never misread.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .._version import __version__
from ..model.params import FIELDS, SECTIONS, ParameterError
from .grid import Sweep
from .schema import CAUSES, DONE, MEASURES, OUTCOMES, SUMMARY_NAMES, VARIABLES, labels, var_attrs

STORE_FORMAT = 4  # 4: with distance_m; 3: without it; 2: without the actuator's work; 1: causes
#                   as indices into a text table
FINGERPRINT_ATTR = "spinewalk_sweep"
LAYOUT_ATTR = "spinewalk_store_layout"
_FORMATS = {1: "causes as indices into a table of texts",  # what older formats held
            2: "summaries without the actuator's work and cost of transport",
            3: "summaries without the distance walked (distance_m) and the terrain's causes"}

# ---- blocks: the unit of work and of storage ----------------------------------------------------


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



# ---- what identifies a sweep --------------------------------------------------------------------


def fingerprint(sweep: Sweep) -> dict[str, Any]:
    """What identifies a sweep in its store (JSON-ready): the codes of its tables, no texts."""
    return {"format": STORE_FORMAT, "spinewalk_version": __version__,
            "grid": sweep.axes, "base": sweep.base,
            "outcomes": list(OUTCOMES), "cause_codes": list(CAUSES)}


def coord_attrs(name: str) -> dict[str, Any]:
    info = SECTIONS[FIELDS[name]].model_fields[name]
    return {"description": info.description or name}


def dataset_attrs(sweep: Sweep) -> dict[str, Any]:
    return {"title": "spinewalk sweep over " + " x ".join(sweep.dims),
            "spinewalk_version": __version__,
            FINGERPRINT_ATTR: json.dumps(fingerprint(sweep))}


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
        ds = xr.Dataset({v.name: (dims, self.data[v.name], var_attrs(v))
                         for v in (*VARIABLES, DONE)}, coords=self.sweep.coords())
        for name in dims:
            ds[name].attrs.update(coord_attrs(name))
        ds.attrs.update(dataset_attrs(self.sweep))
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
            attrs = {**dataset_attrs(sweep), LAYOUT_ATTR: json.dumps(
                {"dims": list(sweep.dims), "chunks": list(layout.chunks)})}
            with _quiet_zarr():
                root = zarr.open_group(tmp, mode="w-", zarr_format=3, attributes=attrs)
                for name, values in sweep.coords().items():
                    arr = root.create_array(name, shape=values.shape, dtype=values.dtype,
                                            chunks=values.shape, dimension_names=(name,),
                                            attributes=coord_attrs(name))
                    arr[:] = values
                for var in (*VARIABLES, DONE):
                    root.create_array(var.name, shape=sweep.shape, dtype=var.dtype,
                                      chunks=layout.chunks, fill_value=var.fill,
                                      dimension_names=sweep.dims, attributes=var_attrs(var))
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
    """What sweep made the store at ``path``; ParameterError if it is not a sweep store, or one
    of another store format (never misread: an old store's codes mean other things)."""
    path = Path(path)
    meta = path / "zarr.json"
    if not path.is_dir() or not meta.is_file():
        raise ParameterError(f"{path} exists and is not a spinewalk sweep store (no zarr.json); "
                             f"choose another --store path")
    try:
        attrs = json.loads(meta.read_text()).get("attributes", {})
        found = json.loads(attrs[FINGERPRINT_ATTR])
    except (KeyError, ValueError, TypeError):
        raise ParameterError(f"{path} is a Zarr store but not one made by spinewalk sweep "
                             f"(no '{FINGERPRINT_ATTR}' record); choose another --store path"
                             ) from None
    version = found.get("format") if isinstance(found, dict) else None
    if version == STORE_FORMAT:
        return found
    if isinstance(version, int) and version > STORE_FORMAT:
        raise ParameterError(f"store {path} was written by a newer spinewalk (format {version}); "
                             f"this version reads format {STORE_FORMAT}: upgrade spinewalk to "
                             f"read it, or use a new --store path to recompute")
    what = f" ({_FORMATS[version]})" if version in _FORMATS else ""
    raise ParameterError(f"store {path} was written by spinewalk format {version}{what}; this "
                         f"version reads format {STORE_FORMAT}: delete it or use a new --store "
                         f"path to recompute")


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
    want = fingerprint(sweep)
    diffs = []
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
    for key in ("outcomes", "cause_codes"):
        if found.get(key) != want[key]:
            diffs.append(f"its table of {key.replace('_', ' ')} differs from this spinewalk's")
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


# ---- reading results ----------------------------------------------------------------------------


def pending_points(ds: xr.Dataset) -> int:
    return int((~ds["done"].values.astype(bool)).sum())


def export(ds_or_store: xr.Dataset | str | Path, path: str | Path) -> Path:
    """Write a finished sweep to netCDF (``.nc``, codes as stored) or CSV (``.csv``, one row per
    point, outcome and cause as texts). Refuses an unfinished one."""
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
        order = ["outcome", "cause"] + [v.name for v in MEASURES] + ["done"]
        table[order].to_dataframe().to_csv(path)
    return path
