"""``spinewalk mfpt``: the mean first-passage time on rough ground (spinewalk.analysis.mfpt)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape
from rich.table import Table

from ..model.params import ParameterError, make_config
from .common import (
    ConfigOpt,
    JsonOpt,
    PresetOpt,
    SetOpt,
    check_output,
    check_output_dir,
    check_workers,
    err_console,
    fail,
    gather_params,
    interruptible,
    note_compiling,
    one_line,
    print_json,
)
from .plotting import check_figure_path
from .studies import DaskLocalOpt, NoProgressOpt, SchedulerOpt, WorkersOpt

RunsOpt = Annotated[int, typer.Option("--runs", min=1, help="Monte Carlo runs, each on its own "
                                      "terrain (terrain_seed = --seed + i)")]
MaxStepsOpt = Annotated[int, typer.Option("--max-steps", min=1, help="a run ends at its first "
                                          "failure or after this many front steps")]
SeedOpt = Annotated[int, typer.Option("--seed", min=0, help="terrain_seed of the first run")]
MethodOpt = Annotated[str, typer.Option("--method", help="mc (Monte Carlo) or mesh (the mesh "
                                        "method on the step terrain, terrain = steps)")]
StoreOpt = Annotated[Path | None, typer.Option(
    "--store", help="Zarr store of the runs, written as chunks finish; an existing one is "
                    "resumed; default: none, kept in memory only")]
PlotOpt = Annotated[Path | None, typer.Option(
    "--plot", help="write the histogram of the steps to failure to PNG, PDF or SVG")]


def _interrupted(store: Path | None) -> str:
    if store is None or not store.exists():
        return "interrupted: nothing was saved (give --store PATH.zarr to keep finished runs)"
    from ..studies.sweep import open_sweep

    done = open_sweep(store)["done"].values
    return (f"interrupted after {int(done.sum())} of {done.size} runs; finished runs are kept in "
            f"{store}; rerun the same command to resume")


def mfpt(
    runs: RunsOpt = 100,
    max_steps: MaxStepsOpt = 1000,
    seed: SeedOpt = 0,
    workers: WorkersOpt = None,
    method: MethodOpt = "mc",
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    store: StoreOpt = None,
    scheduler: SchedulerOpt = None,
    dask_local: DaskLocalOpt = None,
    plot: PlotOpt = None,
    no_progress: NoProgressOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Mean first-passage time on rough ground: Monte Carlo runs on independent terrains (the
    censored maximum-likelihood estimate, its exact Poisson 95% interval, the failure modes), or
    the mesh method on the step terrain; docs/model.md, Stochastic stability."""
    from ..analysis.mfpt import METHODS
    from ..analysis.mfpt import mfpt as run_mfpt

    with interruptible(lambda: _interrupted(store)):
        try:
            if method not in METHODS:
                raise ParameterError(f"--method must be one of {', '.join(METHODS)}; got "
                                     f"'{method}'")
            check_workers("--workers", workers)
            if plot is not None:
                check_figure_path(plot)
                check_output(plot, "--plot")
            if store is not None and not store.exists():
                check_output_dir(store, "--store")
            params = gather_params(config, set_, preset)
            make_config(**params)  # every value checked before any work
            note_compiling()
            result = run_mfpt(params, runs=runs, max_steps=max_steps, seed=seed, method=method,
                              workers=workers, scheduler=scheduler, dask_local=dask_local,
                              store=store, progress=not no_progress and not as_json)
        except ParameterError as err:
            fail(str(err))
        except OSError as err:  # a full disk under the store
            err_console.print(f"[bold red]error:[/] {escape(one_line(str(err)))}", soft_wrap=True)
            raise typer.Exit(code=1) from None
    if plot is not None and result.estimate is not None:
        from ..plots.mfpt import mfpt_figure

        mfpt_figure(result, plot, title=_title(params))
    out = result.to_dict()
    if as_json:
        print_json(out)
        return
    _print(out, plot)


def _title(params: dict[str, Any]) -> str:
    c = make_config(**params)
    t = c.terrain
    return (f"{t.terrain} terrain, sigma = {t.terrain_sigma:g} m, alpha = {c.spine.alpha:g} deg, "
            f"kappa = {c.spine.kappa:g}, k = {c.spine.k:g} N/m, c = {c.spine.c:g} N s/m")


def _print(out: dict[str, Any], plot: Path | None) -> None:
    from rich.console import Console

    table = Table(title=f"mean first-passage time ({out['method']})", show_header=False)
    for key, value in out.items():
        if key in ("histogram", "method"):
            continue
        if isinstance(value, float):
            value = f"{value:.6g}"
        table.add_row(key, str(value))
    console = Console()
    console.print(table)
    if plot is not None:
        console.print(f"wrote {plot}")


def register(app: typer.Typer) -> None:
    app.command()(mfpt)
