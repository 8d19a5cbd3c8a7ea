"""The ``spinewalk`` command line: the app, its root options and the commands' registration.

Every command takes the walker's parameters by their docs/model.md names (``--set k=200``,
``--config FILE.toml``; ``spinewalk params`` lists them). Bad input prints one message and exits
with code 2, an interrupt (Ctrl-C) prints one line and exits with code 130, never a traceback.
The commands live one group a module: ``simulate``, ``studies`` (sweep, reproduce), ``gait``
(gait, continue, basin, modes), ``params``, ``animate``, ``optimize`` (optimize, study
report) and ``explore`` (the web app); ``common`` holds what they share.
"""

from __future__ import annotations

from typing import Annotated

import typer

from . import animate, explore, gait, optimize, params, simulate, studies

app = typer.Typer(
    add_completion=True, no_args_is_help=True, pretty_exceptions_enable=False,
    # Plain help text: rich markup would read the units "[deg]", "[s]" as tags and drop them.
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
    help="Passive dynamic walking of a combined rimless wheel with a tensegrity spine: simulate, "
         "sweep, analyse.")


def _print_version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"spinewalk {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option(
        "--version", is_eager=True, callback=_print_version,
        help="print the version and exit")] = False,
) -> None:
    """Passive dynamic walking of a combined rimless wheel with a tensegrity spine."""


simulate.register(app)
studies.register(app)
gait.register(app)
params.register(app)
animate.register(app)
optimize.register(app)
explore.register(app)


def main() -> None:  # pragma: no cover - console entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    app()
