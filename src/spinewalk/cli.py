"""The ``spinewalk`` command line.

Every command takes the walker's parameters by MODEL.md name (``--set k=200``, ``--config
FILE.toml``); bad input prints one message and exits with code 2, never a traceback.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .params import ParameterError, load_toml, parse_assignment

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Passive dynamic walking of a combined rimless wheel with a tensegrity "
                       "spine: simulate, sweep, analyse.")
err_console = Console(stderr=True)


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="print the version and exit")] = False,
) -> None:
    """Passive dynamic walking of a combined rimless wheel with a tensegrity spine."""
    if version:
        from . import __version__

        typer.echo(f"spinewalk {__version__}")
        raise typer.Exit()

ConfigOpt = Annotated[Optional[Path], typer.Option("--config", help="TOML file of parameters "
                                                   "(MODEL.md names, flat or [walker]/[spine]/[run])")]
SetOpt = Annotated[Optional[list[str]], typer.Option("--set", help="NAME=VALUE, repeatable, "
                                                     "e.g. --set k=200 --set cable=tension_only")]
AlphaOpt = Annotated[Optional[float], typer.Option("--alpha", help="angle between the rods [deg]")]
KappaOpt = Annotated[Optional[float], typer.Option("--kappa", help="d / L, where the rods cross")]
TEndOpt = Annotated[Optional[float], typer.Option("--t-end", help="simulated time [s]")]
JsonOpt = Annotated[bool, typer.Option("--json", help="print one JSON object on stdout")]


def fail(message: str) -> None:
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False)
    raise typer.Exit(code=2)


def gather_params(config: Path | None, sets: list[str] | None, **named: Any) -> dict[str, Any]:
    """Parameters from --config, then --set, then the named flags (later wins)."""
    params: dict[str, Any] = {}
    if config is not None:
        params.update(load_toml(config))
    for text in sets or []:
        name, value = parse_assignment(text)
        params[name] = value
    params.update({k: v for k, v in named.items() if v is not None})
    return params


def json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(obj: Any) -> None:
    sys.stdout.write(json.dumps(json_ready(obj)) + "\n")


def summary_table(summary: dict[str, Any], title: str) -> Table:
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("measure")
    table.add_column("value", justify="right")
    for key, value in summary.items():
        if isinstance(value, float):
            text = f"{value:.6g}" if abs(value) >= 1e-3 or value == 0 else f"{value:.3e}"
        else:
            text = "none" if value is None else str(value)
        table.add_row(key, text)
    return table


@app.command()
def simulate(
    alpha: AlphaOpt = None,
    kappa: KappaOpt = None,
    config: ConfigOpt = None,
    set_: SetOpt = None,
    t_end: TEndOpt = None,
    out: Annotated[Optional[Path], typer.Option("--out", help="save the time series and events "
                                                "(.nc netCDF4 or .csv)")] = None,
    plot: Annotated[Optional[Path], typer.Option("--plot", help="write the paper's Fig. 5/6 "
                                                 "for this run (PNG, PDF or SVG)")] = None,
    as_json: JsonOpt = False,
) -> None:
    """Simulate one run (default: the paper's best point, 40 s) and print its summary."""
    from .simulate import simulate as run_simulation

    try:
        params = gather_params(config, set_, alpha=alpha, kappa=kappa, t_end=t_end)
        if out is not None and out.suffix.lower() not in (".nc", ".csv"):
            raise ParameterError(f"--out must end in .nc or .csv, got '{out.name}'")
        if plot is not None and plot.suffix.lower() not in (".png", ".pdf", ".svg"):
            raise ParameterError(f"--plot must end in .png, .pdf or .svg, got '{plot.name}'")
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
        from .figures import trajectory_figure

        trajectory_figure(traj, plot)
    if as_json:
        print_json(summary)
        return
    console = Console()
    c = traj.config
    console.print(summary_table(summary, f"spinewalk: alpha = {c.spine.alpha:g} deg, "
                                         f"kappa = {c.spine.kappa:g}, t_end = {c.run.t_end:g} s"))
    for path, what in ((out, "time series"), (plot, "figure")):
        if path is not None:
            console.print(f"{what} written to {path}")


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    app()
