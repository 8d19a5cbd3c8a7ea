"""``spinewalk explore``: the local web app (docs/explore.md). Panel and Bokeh are imported inside
the command, so that ``spinewalk --help`` does not load them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from ..model.params import ParameterError
from .common import EXIT_INTERRUPTED, fail, say

LOCAL = ("localhost", "127.0.0.1")


def explore(
    stores: Annotated[list[Path] | None, typer.Argument(
        help="sweep stores (spinewalk sweep --store) to list in the study panel",
        show_default=False)] = None,
    port: Annotated[int, typer.Option("--port", min=1, max=65535,
                                      help="port to serve on")] = 5006,
    host: Annotated[str, typer.Option(
        "--host", help="address to listen on; default localhost (this machine only). Another "
                       "address shares the app on a network WITHOUT authentication: anyone who "
                       "reaches it can run simulations")] = "localhost",
    no_browser: Annotated[bool, typer.Option("--no-browser",
                                             help="do not open a browser tab")] = False,
    timeout: Annotated[float, typer.Option(
        "--timeout", help="a run longer than this is cut off [s]")] = 10.0,
) -> None:
    """A local web app: every parameter with live re-simulation, the walker animated with its
    traces, sweep stores as clickable maps, the limit cycle on demand, compare and export."""
    try:
        if not (math.isfinite(timeout) and timeout > 0):
            raise ParameterError(f"--timeout must be a finite number > 0, got {timeout}")
        for path in stores or []:
            from ..studies.store import read_fingerprint

            read_fingerprint(path)  # a path that is not a sweep store: one line, exit 2
    except ParameterError as err:
        fail(str(err))
    from ..explore.app import serve

    if host not in LOCAL:
        say(f"warning: serving on {host} without authentication: anyone who can reach "
            f"{host}:{port} can use it")
    say(f"spinewalk explore on http://{'localhost' if host in LOCAL else host}:{port} "
        f"(Ctrl-C stops it)")
    try:
        # Returns when Ctrl-C stops the server's loop (Bokeh's server handles the SIGINT itself).
        serve([str(p) for p in stores or []], port=port, host=host, show=not no_browser,
              timeout_s=timeout)
    except KeyboardInterrupt:
        pass
    except OSError as err:
        fail(f"cannot serve on {host}:{port}: {err.strerror or err}")
    say("interrupted: the explorer stopped (nothing to save)")
    raise typer.Exit(code=EXIT_INTERRUPTED)


def register(app: typer.Typer) -> None:
    app.command()(explore)
