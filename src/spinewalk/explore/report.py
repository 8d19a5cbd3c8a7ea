"""What the explorer writes as text: the summary table, the diff against a pinned design, and the
current design as TOML and as the equivalent ``spinewalk simulate`` command line.

Values are formatted by :func:`spinewalk.summary.format_value`, the function ``spinewalk
simulate`` prints with, so the page shows the digits the command line shows.
"""

from __future__ import annotations

import json
import shlex
from html import escape
from typing import Any

from ..model.params import SECTIONS, Config, extra_cables_text
from ..summary import SUMMARY_FIELDS, format_value

#: The summary fields shown first (the issue's headline measures); the others follow.
HEADLINE = ("outcome", "cause", "speed_mps", "step_period_s", "gait_period", "energy_residual_rel")


def _ordered() -> list:
    first = [f for f in SUMMARY_FIELDS if f.name in HEADLINE]
    first.sort(key=lambda f: HEADLINE.index(f.name))
    return first + [f for f in SUMMARY_FIELDS if f.name not in HEADLINE]


def _unit(f) -> str:
    return "" if f.units in ("", "1") else f.units


def summary_html(summary: dict[str, Any], note: str = "") -> str:
    """The summary as an HTML table; each value cell carries ``data-key`` (for tests and
    screen readers)."""
    rows = []
    for f in _ordered():
        style = " style='font-weight:bold'" if f.name in HEADLINE else ""
        rows.append(f"<tr{style}><td title='{escape(f.description)}'>{f.name}</td>"
                    f"<td class='sw-value' data-key='{f.name}' style='text-align:right'>"
                    f"{escape(format_value(summary[f.name]))}</td><td>{escape(_unit(f))}</td></tr>")
    extra = f"<div class='sw-note' style='color:#666'>{escape(note)}</div>" if note else ""
    return ("<table class='sw-summary' style='font-size:12px;border-collapse:collapse'>"
            "<tr><th>measure</th><th>value</th><th>units</th></tr>" + "".join(rows)
            + "</table>" + extra)


def diff_html(pinned: dict[str, Any], current: dict[str, Any], pinned_params: dict[str, Any],
              current_params: dict[str, Any]) -> str:
    """The pinned design against the current one: the parameters that differ, then every summary
    field (the difference where both are numbers)."""
    prows = "".join(f"<tr><td>{k}</td><td>{escape(format_value(pinned_params.get(k)))}</td>"
                    f"<td>{escape(format_value(current_params.get(k)))}</td><td></td></tr>"
                    for k in sorted(set(pinned_params) | set(current_params))
                    if pinned_params.get(k) != current_params.get(k))
    rows = []
    for f in _ordered():
        a, b = pinned[f.name], current[f.name]
        delta = ""
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and a != b:
            delta = format_value(float(b) - float(a))
        mark = " style='background:#fff3cd'" if a != b else ""
        rows.append(f"<tr{mark}><td>{f.name}</td><td>{escape(format_value(a))}</td>"
                    f"<td class='sw-diff' data-key='{f.name}'>{escape(format_value(b))}</td>"
                    f"<td>{escape(delta)}</td></tr>")
    head = "<tr><th></th><th>pinned</th><th>current</th><th>current - pinned</th></tr>"
    params = ("<tr><td colspan=4><b>parameters that differ</b></td></tr>" + prows) if prows else ""
    return ("<table class='sw-compare' style='font-size:12px'>" + head + params
            + "<tr><td colspan=4><b>summary</b></td></tr>" + "".join(rows) + "</table>")


def declared(config: Config) -> dict[str, dict[str, Any]]:
    """The parameters as set, by section (l_c and I_l None when they follow the rod)."""
    return {section: getattr(config, section).model_dump(by_alias=True) for section in SECTIONS}


def changed(config: Config) -> dict[str, Any]:
    """The parameters that differ from the model's defaults, by name (as ``spinewalk simulate``
    titles its table)."""
    default = declared(Config())
    return {k: v for s, values in declared(config).items() for k, v in values.items()
            if v != default[s][k]}


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are TOML's
    return repr(value)


def to_toml(config: Config) -> str:
    """Every parameter of ``config`` as a TOML file for ``spinewalk simulate --config`` (an unset
    l_c or I_l is left out: it follows the rod)."""
    lines = ["# spinewalk design (spinewalk explore); run: spinewalk simulate --config FILE.toml"]
    for section, values in declared(config).items():
        lines.append(f"\n[{section}]")
        model = SECTIONS[section]
        for name, value in values.items():
            if value is None or name == "extra_cable":
                continue
            doc = model.model_fields[name].description or ""
            lines.append(f"{name} = {_toml_value(value)}  # {doc}")
    for record in declared(config)["spine"]["extra_cable"]:  # an array of tables
        lines.append("\n[[spine.extra_cable]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in record.items() if v is not None]
    return "\n".join(lines) + "\n"


def _set_value(value: Any) -> str:
    if isinstance(value, (list, tuple)):  # extra cables
        return extra_cables_text(value)
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, float) else str(value)


def command_line(config: Config) -> str:
    """The ``spinewalk simulate`` command that runs ``config`` (its changed parameters as
    ``--set NAME=VALUE``, floats at full precision)."""
    parts = ["spinewalk", "simulate"]
    for name, value in changed(config).items():
        parts += ["--set", f"{name}={_set_value(value)}"]
    return shlex.join(parts)
