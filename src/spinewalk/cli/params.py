"""``spinewalk params``: every parameter with its unit, default, allowed range and description,
read from the pydantic models of model/params.py (so that it cannot drift from them)."""

from __future__ import annotations

import re
import typing
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table
from rich.text import Text

from ..model.params import FIELDS, SECTIONS, ParameterError, _allowed
from ..model.presets import PRESETS, get_preset
from .common import JsonOpt, fail, print_json

_UNIT = re.compile(r"\s*\[([^\]]+)\]")  # the first "[unit]" of a description


def _choices(annotation: Any) -> list[Any] | None:
    if annotation is bool:
        return [True, False]
    if typing.get_origin(annotation) is typing.Literal:
        return list(typing.get_args(annotation))
    return None


def _bounds(info: Any) -> dict[str, float]:
    out = {}
    for c in info.metadata:
        for attr in ("gt", "ge", "lt", "le"):
            if getattr(c, attr, None) is not None:
                out[attr] = getattr(c, attr)
    return out


def describe(name: str) -> dict[str, Any]:
    """One parameter as a plain dict: section, type, unit, default, allowed values, description."""
    section = FIELDS[name]
    info = SECTIONS[section].model_fields[name]
    text = info.description or ""
    match = _UNIT.search(text)
    unit = match.group(1) if match else ""
    description = _UNIT.sub("", text, count=1).strip() if match else text
    choices = _choices(info.annotation)
    allowed = (" | ".join(str(c).lower() if isinstance(c, bool) else str(c) for c in choices)
               if choices else _allowed(name))
    kind = info.annotation if isinstance(info.annotation, type) else None
    return {"name": name, "section": section,
            "type": kind.__name__ if kind is not None else
            ("str" if choices else "float or unset"),
            "unit": unit, "default": info.default, "allowed": allowed or "any",
            "bounds": _bounds(info), "choices": choices, "description": description}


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
