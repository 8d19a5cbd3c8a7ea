"""``spinewalk simulate``: one run, its summary, and optionally its time series and figure."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from ..model.params import Config, ParameterError, make_config
from .common import (
    DATA_SUFFIXES,
    FIGURE_SUFFIXES,
    AlphaOpt,
    ConfigOpt,
    JsonOpt,
    KappaOpt,
    PresetOpt,
    SetOpt,
    TEndOpt,
    assignments,
    check_output,
    fail,
    gather_params,
    interruptible,
    note_compiling,
    print_json,
    summary_table,
)
from .plotting import check_run_plot


def _declared(config: Config) -> dict[str, Any]:
    # The fields as set, l_c and I_l None when they follow the rod (not resolved as in flat()).
    return {**config.walker.model_dump(), **config.spine.model_dump(),
            **config.actuation.model_dump(), **config.run.model_dump()}


def changed_parameters(config: Config) -> dict[str, Any]:
    """The parameters of ``config`` that differ from the model's defaults, by name (a derived
    l_c or I_l that follows a changed rod is not one of them)."""
    default = _declared(Config())
    return {k: v for k, v in _declared(config).items() if v != default[k]}


def run_title(command: str, config: Config) -> str:
    changed = changed_parameters(config)
    return f"spinewalk {command}: " + (assignments(changed) if changed else "the model's defaults")


def simulate(
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    preset: PresetOpt = None,
    set_: SetOpt = None,
    t_end: TEndOpt = None,
    out: Annotated[Path | None, typer.Option("--out", help="save the time series and events "
                                                "(.nc netCDF4 or .csv); default: none")] = None,
    plot: Annotated[Path | None, typer.Option("--plot", help="write the paper's Fig. 5/6 for "
                                                 "this run (.png, .pdf or .svg); default: none")]
    = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate one run (default: the paper's best point, 40 s) and print its summary; --json
    also echoes every parameter used."""
    from ..simulate import simulate as run_simulation

    with interruptible("interrupted: nothing was saved"):
        try:
            check_output(out, "--out", DATA_SUFFIXES)
            check_output(plot, "--plot", FIGURE_SUFFIXES)
            params = gather_params(config, set_, preset, alpha=alpha, kappa=kappa, t_end=t_end)
            make_config(**params)
            check_run_plot(plot, params)
            note_compiling()
            traj = run_simulation(**params)
        except ParameterError as err:
            fail(str(err))
        summary = traj.summary()
        if out is not None:
            if out.suffix.lower() == ".nc":
                traj.to_netcdf(out)
            else:
                traj.to_csv(out)
        if plot is not None:
            from ..plots.figures import trajectory_figure

            trajectory_figure(traj, plot)
    if as_json:
        print_json({**summary, "parameters": traj.config.flat()})
        return
    console = Console()
    console.print(summary_table(summary, run_title("simulate", traj.config)))
    for path, what in ((out, "time series"), (plot, "figure")):
        if path is not None:
            console.print(f"{what} written to {path}")


def register(app: typer.Typer) -> None:
    app.command()(simulate)
