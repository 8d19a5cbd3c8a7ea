"""``spinewalk params``: every parameter with its unit, default, allowed range and description
(``model.catalog.describe``, read from the pydantic models, so that it cannot drift from them);
``spinewalk presets``: the presets."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from ..model.catalog import describe
from ..model.params import FIELDS, ParameterError
from ..model.presets import PRESETS, get_preset
from .common import JsonOpt, fail, print_json


def params(
    names: Annotated[list[str] | None, typer.Argument(
        help="only these parameters (default: all)", show_default=False)] = None,
    as_json: JsonOpt = False,
) -> None:
    """Every parameter of the model (the names of --set, --config and --grid), with its unit,
    default, allowed range and description; see docs/model.md for the physics."""
    unknown = [n for n in names or [] if n not in FIELDS]
    if unknown:
        fail(f"unknown parameter '{unknown[0]}' (known: {', '.join(FIELDS)})")
    rows = [describe(n) for n in (names or FIELDS)]
    if as_json:
        print_json(rows)
        return
    table = Table(title="spinewalk parameters (--set NAME=VALUE, --config FILE.toml)",
                  header_style="bold")
    for col, justify in (("name", "left"), ("unit", "left"), ("default", "right"),
                         ("allowed", "left"), ("description", "left")):
        table.add_column(col, justify=justify, overflow="fold", no_wrap=col in ("name", "default"),
                         ratio=1 if col == "description" else None)
    for r in rows:
        default = r["default"]
        text = "derived" if default is None else (str(default).lower() if isinstance(default, bool)
                                                  else f"{default:g}" if isinstance(default, float)
                                                  else str(default))
        # Text, not markup: "[0, 1)" or a unit must not be read as rich tags.
        table.add_row(*(Text(v) for v in (r["name"], r["unit"], text, r["allowed"],
                                          r["description"])))
    Console().print(table)


def presets(
    names: Annotated[list[str] | None, typer.Argument(
        help="only these presets (default: all)", show_default=False)] = None,
    as_json: JsonOpt = False,
) -> None:
    """The presets of --preset NAME: what each is for, where its values come from and every
    parameter it sets (all others keep docs/model.md's defaults)."""
    try:
        chosen = [get_preset(n) for n in names or PRESETS]
    except ParameterError as err:
        fail(str(err))
    rows = [{"name": p.name, "summary": p.summary, "source": p.source, "params": dict(p.params)}
            for p in chosen]
    if as_json:
        print_json(rows)
        return
    table = Table(title="spinewalk presets (--preset NAME; --config, --set and flags win over it)",
                  header_style="bold")
    for col in ("name", "what it is", "sets", "source"):
        table.add_column(col, overflow="fold", ratio=None if col == "name" else 1)
    for r in rows:
        sets = "\n".join(f"{k} = {v}" for k, v in r["params"].items()) or "nothing (all defaults)"
        table.add_row(*(Text(v) for v in (r["name"], r["summary"], sets, r["source"])))
    Console().print(table)


def register(app: typer.Typer) -> None:
    app.command()(params)
    app.command()(presets)
