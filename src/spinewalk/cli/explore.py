"""``spinewalk explore``: the local web app (docs/explore.md). Panel and Bokeh are imported inside
the command, so that ``spinewalk --help`` does not load them."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer

from ..model.params import ParameterError
from .common import EXIT_INTERRUPTED, fail, say


def explore(
    stores: Annotated[list[Path] | None, typer.Argument(
        help="sweep stores (spinewalk sweep --store) to list in the study panel",
        show_default=False)] = None,
    port: Annotated[int, typer.Option("--port", min=1, max=65535,
                                      help="port to serve on")] = 5006,
    host: Annotated[str, typer.Option(
        "--host", help="address to listen on; default localhost (this machine only). Another "
                       "address (e.g. 0.0.0.0) shares the app on a network: every request then "
                       "needs the token printed at start")] = "localhost",
    token: Annotated[str | None, typer.Option(
        "--token", envvar="SPINEWALK_TOKEN",
        help="the token every request must carry (?token=... in the URL, then a cookie); at "
             "least 16 characters of A-Z a-z 0-9 - _; default: a new random one, printed at "
             "start (the environment variable keeps it out of the process list)",
        show_default=False)] = None,
    no_token: Annotated[bool, typer.Option(
        "--no-token", help="no token (only with a localhost --host): anyone with an account on "
                           "this machine can then open the page")] = False,
    root: Annotated[Path, typer.Option(
        "--root", help="the page opens stores, studies and terrain files only under this "
        "directory")] = Path("."),
    no_browser: Annotated[bool, typer.Option("--no-browser",
                                             help="do not open a browser tab")] = False,
    timeout: Annotated[float, typer.Option(
        "--timeout", help="a run longer than this is cut off [s]")] = 10.0,
) -> None:
    """A local web app: every parameter with live re-simulation, the walker animated with its
    traces, sweep stores as clickable maps, the limit cycle on demand, compare and export."""
    from ..explore.security import Root, check_token, is_local, new_token

    try:
        if not (math.isfinite(timeout) and timeout > 0):
            raise ParameterError(f"--timeout must be a finite number > 0, got {timeout}")
        if no_token and token is not None:
            raise ParameterError("--token and --no-token exclude each other")
        if no_token and not is_local(host):
            raise ParameterError(f"--no-token is only for localhost: --host {host} shares the "
                                 f"explorer on a network, where every request needs a token")
        if token is not None:
            check_token(token)
        Root(root)
        for path in stores or []:
            from ..studies.store import read_fingerprint

            read_fingerprint(path)  # a path that is not a sweep store: one line, exit 2
    except ParameterError as err:
        fail(str(err))
    from ..explore.app import serve, url_of

    secret = None if no_token else token or new_token()
    say(f"spinewalk explore on {url_of(host, port, secret)} (Ctrl-C stops it)")
    if secret is not None and token is None:
        say("open that URL (it holds the token, which every request needs; a cookie keeps it "
            "after the first page)")
    say(f"stores, studies and terrain files open from under {Root(root).path} (--root)")
    try:
        # Returns when Ctrl-C stops the server's loop (Bokeh's server handles the SIGINT itself).
        serve([str(p) for p in stores or []], port=port, host=host, show=not no_browser,
              timeout_s=timeout, token=secret, root=str(root))
    except KeyboardInterrupt:
        pass
    except ParameterError as err:
        fail(str(err))
    except OSError as err:
        fail(f"cannot serve on {host}:{port}: {err.strerror or err}")
    say("interrupted: the explorer stopped (nothing to save)")
    raise typer.Exit(code=EXIT_INTERRUPTED)


def register(app: typer.Typer) -> None:
    app.command()(explore)
