"""The ``spinewalk`` command line: the app, its root options and the commands' registration.

Every command takes the walker's parameters by their docs/model.md names (``--set k=200``,
``--config FILE.toml``; ``spinewalk params`` lists them). Bad input prints one message and exits
with code 2, an interrupt (Ctrl-C) prints one line and exits with code 130, never a traceback.
The commands live one group a module: ``simulate``, ``studies`` (sweep, reproduce), ``gait``
(gait, continue, basin, modes), ``params``, ``animate``, ``optimize`` (optimize, study
report) and ``explore`` (the web app); ``common`` holds what they share.
"""

from __future__ import annotations

import atexit
import functools
import importlib
import os
import sys
from typing import Annotated, NoReturn

import typer
from typer.core import TyperCommand, TyperGroup

# Every command: the module that registers it, and the line `spinewalk --help` shows for it. The
# modules are imported only when their command runs (or its --help is asked for), so that
# `spinewalk --help` does not load the model's parameters, numpy or the kernel;
# tests/test_cli.py checks that these lines are the commands' own short help.
COMMANDS = {
    "simulate": ("simulate", "Simulate one run (default: the paper's best point, 40 s) and print "
                             "its summary; --json also echoes every parameter used."),
    "sweep": ("studies", "Sweep any parameters over a grid; summaries of every point as an "
                         "xarray Dataset, streamed to a resumable Zarr store, on local processes "
                         "or a Dask cluster."),
    "reproduce": ("studies", "Regenerate the paper's Fig. 4-8, an animation and report.md."),
    "gait": ("gait", "The limit cycle (Newton shooting on the return map at the front "
                     "touchdown) with its Floquet multipliers, from a simulated guess; finds "
                     "unstable cycles too."),
    "continue": ("gait", "Pseudo-arclength continuation of a cycle in one parameter, with fold, "
                         "period-doubling and Neimark-Sacker detection; optionally the doubled "
                         "branch and a brute-force diagram."),
    "basin": ("gait", "Basins of attraction: which gait (cycle, by period and foot gap) or "
                      "failure each start reaches, over a grid of two start quantities about "
                      "the paper's Eq."),
    "modes": ("gait", "Linearised spine modes about the rest shape (wheels in stance) against "
                      "the gait's step frequency; with --grid, the alpha x kappa resonance "
                      "study."),
    "params": ("params", "Every parameter of the model (the names of --set, --config and "
                         "--grid), with its unit, default, allowed range and description; see "
                         "docs/model.md for the physics."),
    "presets": ("params", "The presets of --preset NAME: what each is for, where its values "
                          "come from and every parameter it sets (all others keep "
                          "docs/model.md's defaults)."),
    "animate": ("animate", "Animate one run (default: the paper's best point, 40 s; shown: its "
                           "last 3 s): wheels, rods and the four cables coloured by tension "
                           "(blue: a linear cable pushing)."),
    "optimize": ("optimize", "Search designs with Optuna (resumable, parallel, "
                             "multi-objective)."),
    "explore": ("explore", "A local web app: every parameter with live re-simulation, the "
                           "walker animated with its traces, sweep stores as clickable maps, "
                           "the limit cycle on demand, compare and export."),
    "study": ("optimize", "Work with a recorded optimisation study."),
    "mfpt": ("mfpt", "Mean first-passage time on rough ground: Monte Carlo runs on independent "
                     "terrains (the censored maximum-likelihood estimate, its exact Poisson 95% "
                     "interval, the failure modes), or the mesh method on the step terrain; "
                     "docs/model.md, Stochastic stability."),
    "robustness": ("mfpt", "Does the spine make the walker robust? The MFPT on rough ground "
                           "for five spines against sigma, over the Fig. 4 grid, and against k "
                           "and c; figures and report.md."),
}
SHORT_HELP_GIVEN = frozenset({"reproduce", "optimize"})  # registered with short_help=: not cut
# The settings every command's help and errors are built with (the root's, for the commands).
APP_SETTINGS = dict(
    pretty_exceptions_enable=False,
    # Plain help text: rich markup would read the units "[deg]", "[s]" as tags and drop them.
    rich_markup_mode=None,
)


@functools.cache
def load_commands(module: str) -> dict:
    """The click commands that ``cli.<module>`` registers, by name (built once a process)."""
    sub = typer.Typer(**APP_SETTINGS)
    sub.callback()(lambda: None)  # (a group even for a single command)
    importlib.import_module(f".{module}", __name__).register(sub)
    return typer.main.get_command(sub).commands


class LazyGroup(TyperGroup):
    """The root group: lists the commands from COMMANDS and imports a command's module when
    the command is looked up to run (click's lazily loaded subcommands)."""

    def list_commands(self, ctx) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx, cmd_name: str):
        if cmd_name not in COMMANDS:
            return None
        return load_commands(COMMANDS[cmd_name][0])[cmd_name]

    def format_commands(self, ctx, formatter) -> None:
        # Shortened as click shortens a command's own help for this list.
        limit = formatter.width - 6 - max(map(len, COMMANDS))
        rows = [(name, TyperCommand(name, help=line, short_help=line if name in SHORT_HELP_GIVEN
                                    else None).get_short_help_str(limit))
                for name, (_, line) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


app = typer.Typer(
    cls=LazyGroup, add_completion=True, no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    help="Passive dynamic walking of a combined rimless wheel with a tensegrity spine: simulate, "
         "sweep, analyse.", **APP_SETTINGS)


def _print_version(value: bool) -> None:
    if value:
        from .._version import __version__

        typer.echo(f"spinewalk {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", is_eager=True, callback=_print_version,
        help="print the version and exit")] = False,
) -> None:
    """Passive dynamic walking of a combined rimless wheel with a tensegrity spine."""


def main(prog_name: str | None = None) -> NoReturn:  # the console entry point
    """Run the command line and end the process at once when it is done.

    A normal interpreter exit tears down every module and object, which with numba's compiled
    libraries loaded takes about 0.2 s, a quarter of `spinewalk simulate`'s start-to-end time.
    The command has closed its files, pools and stores by then; what a normal exit still does
    first (the atexit handlers: logging, multiprocessing, finalizers) is done here, the streams
    are flushed, and the process exits with the command's code."""
    try:
        app(prog_name=prog_name)
        code = 0
    except SystemExit as stop:
        code = stop.code
    if isinstance(code, str):  # sys.exit("message")
        print(code, file=sys.stderr)
        code = 1
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (spinewalk ... | head): nothing to say
            pass
    os._exit(code or 0)


if __name__ == "__main__":  # pragma: no cover
    main()
