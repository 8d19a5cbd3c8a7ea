"""``spinewalk sweep`` and ``spinewalk reproduce``: studies over many runs (spinewalk.studies)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ..model.params import ParameterError, make_config
from .common import (
    DATA_SUFFIXES,
    ConfigOpt,
    JsonOpt,
    PresetOpt,
    SetOpt,
    check_input,
    check_out_dir,
    check_output,
    check_output_dir,
    check_workers,
    err_console,
    fail,
    gather_params,
    interruptible,
    note_compiling,
    one_line,
    out_dir_interrupted,
    print_json,
    say,
)
from .plotting import SweepPlotOpt, check_sweep_plot, write_sweep_plot

GridOpt = Annotated[list[str] | None, typer.Option(
    "--grid", help="NAME=start:stop:step (stop included) or NAME=v1,v2,...; repeatable, one "
                   "dimension each; fractions allowed, e.g. --grid kappa=1/15:14/15:1/15")]
StoreOpt = Annotated[Path | None, typer.Option(
    "--store", help="Zarr store written as chunks finish; an existing one is resumed (alone, "
                    "--store PATH resumes the sweep recorded in it); default: none, kept in "
                    "memory only")]
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="local worker processes (default: all cores; 1: in this process)")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="address of a running Dask scheduler, e.g. tcp://10.0.0.5:8786; "
                        "default: none")]
DaskLocalOpt = Annotated[int | None, typer.Option(
    "--dask-local", help="start a Dask LocalCluster with this many workers; default: none")]


def _sweep_report(ds, store: Path | None) -> dict[str, Any]:
    from ..studies.sweep import best_point, outcome_counts, pending_points

    wall = float(ds.attrs.get("wall_time_s", 0.0))
    computed = int(ds.attrs.get("points_computed_now", 0))
    return {
        "dims": {d: int(ds.sizes[d]) for d in ds["outcome"].dims},
        "points": int(ds["outcome"].size),
        "computed_now": computed,
        "resumed": int(ds.attrs.get("points_resumed", 0)),
        "pending": pending_points(ds),
        "outcomes": outcome_counts(ds),
        "fastest": best_point(ds, "speed_mps", "max"),
        "slowest": best_point(ds, "speed_mps", "min"),
        "chunk_retries": int(ds.attrs.get("chunk_retries", 0)),
        "executor": ds.attrs.get("executor"),
        "wall_time_s": wall,
        "points_per_s": computed / wall if wall > 0 and computed else None,
        "store": None if store is None else str(store),
    }


def _interrupted_sweep(store: Path | None) -> str:
    """The line printed on Ctrl-C: what the store keeps and how to go on."""
    if store is None or not store.exists():
        return "interrupted: nothing was saved (give --store PATH.zarr to keep finished chunks)"
    from ..studies.sweep import open_sweep

    done = open_sweep(store)["done"].values
    return (f"interrupted after {int(done.sum())} of {done.size} points; finished chunks are kept "
            f"in {store}; rerun the same command to resume")


def _write_failed(err: OSError, store: Path | None) -> str:
    """The line for a write that failed (a full disk): what failed, and what the store kept."""
    target = err.filename or store
    text = f"cannot write {target}: {err.strerror or err}" if target else f"a write failed: {err}"
    if store is None or not store.exists():
        return text
    try:
        from ..studies.sweep import open_sweep

        done = open_sweep(store)["done"].values
    except Exception:  # noqa: BLE001 - the store itself cannot be read: say so, not why
        return f"{text}; the store {store} could not be read back"
    return (f"{text}; {store} keeps the {int(done.sum())} of {done.size} points finished before: "
            f"free space and rerun the same command to resume")


def _check_sweep_paths(grid_file: Path | None, config: Path | None, store: Path | None,
                       export: list[Path]) -> None:
    if grid_file is not None:
        check_input(grid_file, "--grid-file")
    if config is not None:
        check_input(config, "--config")
    if store is not None:
        if store.exists() and not store.is_dir():
            raise ParameterError(f"--store {store} is a file; a Zarr store is a directory")
        if not store.exists():
            check_output_dir(store, "--store")
    for path in export:
        check_output(path, "--export", DATA_SUFFIXES)


GridFileOpt = Annotated[Path | None, typer.Option(
    "--grid-file", help="TOML file with a [grid] table of axes (lists, 'start:stop:step' "
                        "or {start, stop, step}) and any parameters beside it")]
ChunkSizeOpt = Annotated[int | None, typer.Option(
    "--chunk-size", help="points per chunk of work and of the store (default: ~8 chunks "
                         "per worker, at most 256)")]
ExportOpt = Annotated[list[Path] | None, typer.Option(
    "--export", help="when finished, also write the result to .nc (netCDF) or .csv; "
                     "repeatable; default: none")]
NoProgressOpt = Annotated[bool, typer.Option("--no-progress", help="no progress bar")]


def sweep(
    grid: GridOpt = None,
    grid_file: GridFileOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    store: StoreOpt = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    dask_local: DaskLocalOpt = None,
    chunk_size: ChunkSizeOpt = None,
    export: ExportOpt = None,
    plot: SweepPlotOpt = None,
    no_progress: NoProgressOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Sweep any parameters over a grid; summaries of every point as an xarray Dataset, streamed
    to a resumable Zarr store, on local processes or a Dask cluster."""
    from ..studies.sweep import SweepError, make_sweep, run_sweep

    exports = list(export or [])
    with interruptible(lambda: _interrupted_sweep(store)):
        try:
            _check_sweep_paths(grid_file, config, store, exports)
            check_workers("--workers", workers)
            axes, base = _sweep_axes(grid, grid_file, config, set_, preset, store)
            check_sweep_plot(plot, axes)
            make_sweep(axes, base)  # every value checked: a bad one exits 2 before the note
            if store is None and not exports:
                say("note: nothing will be saved (give --store PATH.zarr or --export FILE.nc to "
                    "keep the results)")
            note_compiling()
            ds = run_sweep(axes, base, store=store, workers=workers, scheduler=scheduler,
                           dask_local=dask_local, chunk_size=chunk_size,
                           progress=not no_progress and not as_json)
            _save_sweep(ds, exports, plot)
        except ParameterError as err:
            fail(str(err))
        except SweepError as err:
            err_console.print(f"[bold red]error:[/] {escape(str(err))}")
            raise typer.Exit(code=1) from None
        except OSError as err:  # a full disk, a file-size limit, a store made read-only
            err_console.print(f"[bold red]error:[/] {escape(one_line(_write_failed(err, store)))}",
                              soft_wrap=True)
            raise typer.Exit(code=1) from None
        report = _sweep_report(ds, store)
    if as_json:
        print_json(report)
        return
    _print_sweep(report, store, exports + ([plot] if plot is not None else []))


def _sweep_axes(grid: list[str] | None, grid_file: Path | None, config: Path | None,
                set_: list[str] | None, preset: str | None,
                store: Path | None) -> tuple[dict[str, list], dict[str, Any]]:
    """(axes, fixed parameters) of the sweep: the --grid-file's, the --grid flags over them
    (each axis once), --config / --set / --preset over the file's parameters; with no axis at
    all, the sweep recorded in an existing --store."""
    from ..studies.sweep import load_sweep_toml, parse_grid_spec, sweep_of_store

    axes: dict[str, list] = {}
    base: dict[str, Any] = {}
    if grid_file is not None:
        axes, base = load_sweep_toml(grid_file)
    base.update(gather_params(config, set_, preset))
    seen: set[str] = set()
    for text in grid or []:
        name, values = parse_grid_spec(text)
        if name in seen:
            raise ParameterError(f"--grid '{name}' is given twice")
        seen.add(name)
        axes[name] = values
    if not axes:
        if store is None or not store.exists():
            raise ParameterError("nothing to sweep: give --grid NAME=SPEC (or --grid-file),"
                                 " or --store PATH of an existing sweep to resume it")
        recorded = sweep_of_store(store)
        axes, base = recorded.axes, {**recorded.base, **base}
    return axes, base


def _save_sweep(ds, exports: list[Path], plot: Path | None) -> None:
    """The finished sweep exported to each file asked for, and its map drawn if asked."""
    from ..studies.sweep import export as export_result

    for path in exports:
        export_result(ds, path)
    write_sweep_plot(ds, plot)


def _print_sweep(report: dict[str, Any], store: Path | None, exports: list[Path]) -> None:
    console = Console()
    table = Table(title="spinewalk sweep over " + " x ".join(
        f"{d} ({n})" for d, n in report["dims"].items()), header_style="bold")
    table.add_column("measure")
    table.add_column("value", justify="right")
    rows = [("points", report["points"]), ("computed now", report["computed_now"]),
            ("resumed from the store", report["resumed"]), ("pending", report["pending"])]
    rows += [(f"outcome: {k}", v) for k, v in report["outcomes"].items()]
    for key in ("fastest", "slowest"):
        point = report[key]
        if point:
            where = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                              for k, v in point.items() if k != "speed_mps")
            rows.append((f"{key} walking point", f"{point['speed_mps']:.6g} m/s at {where}"))
    rows += [("chunk retries", report["chunk_retries"]), ("executor", report["executor"]),
             ("wall time", f"{report['wall_time_s']:.3f} s")]
    if report["points_per_s"]:
        rows.append(("points per second", f"{report['points_per_s']:.1f}"))
    for key, value in rows:
        table.add_row(key, str(value))
    console.print(table)
    for path in ([store] if store is not None else []) + exports:
        console.print(f"written: {path}")


def reproduce(
    out: Annotated[Path, typer.Option(
        "--out", help="directory for the figures, the GIF, the sweep stores and report.md"
    )] = Path("reproduction"),
    quick: Annotated[bool, typer.Option(
        "--quick", help="a coarse version in under a minute")] = False,
    workers: WorkersOpt = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="no progress bars")] = False,
    force: Annotated[bool, typer.Option(
        "--force", help="write into a non-empty --out directory, overwriting its figures and "
                        "report and resuming its sweep stores")] = False,
    preset: PresetOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
) -> None:
    """Regenerate the paper's Fig. 4-8 with this model (docs/model.md's defaults, or a preset's
    reading of what the paper leaves open), an animation at the best point, and report.md
    setting each claim of the paper against what the model shows."""
    from ..studies.reproduce import reproduce as run_reproduction

    with interruptible(out_dir_interrupted(out, "sweep chunks")):
        try:
            check_out_dir(out, force, "sweeps")
            check_workers("--workers", workers)
            params = gather_params(config, set_, preset)
            make_config(**params)  # bad parameters: exit 2 before any work
            words = ["spinewalk reproduce", "--quick" if quick else "",
                     f"--preset {preset}" if preset else "", f"--config {config}" if config else "",
                     *(f"--set {a}" for a in set_ or [])]
            note_compiling()
            result = run_reproduction(out, quick=quick, workers=workers, progress=not no_progress,
                                      params=params, command=" ".join(filter(None, words)))
        except ParameterError as err:
            fail(str(err))
    console = Console()
    console.print(f"report written to {result.report}")
    for path in result.files:
        console.print(f"  {path}")


def register(app: typer.Typer) -> None:
    app.command()(sweep)
    app.command(short_help="Regenerate the paper's Fig. 4-8, an animation and report.md.")(reproduce)
