"""Every parameter described as plain data: section, type, unit, default, allowed values and
description, read from the pydantic models of :mod:`.params` (so that it cannot drift from them).

One description for both of its readers: ``spinewalk params`` (its table and ``--json``) and the
explorer's form (each field's unit, range, slider and choices).
"""

from __future__ import annotations

import re
import typing
from typing import Any

from .params import FIELDS, SECTIONS, ExtraCable, _allowed

_UNIT = re.compile(r"\s*\[([^\]]+)\]")  # the first "[unit]" of a description


def _choices(annotation: Any) -> list[Any] | None:
    args = typing.get_args(annotation)
    if type(None) in args and len(args) == 2:  # an optional choice (``cable_top``): unset or one
        annotation = next(a for a in args if a is not type(None))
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
    records = typing.get_origin(info.annotation) is tuple  # extra_cable: a list of records
    if records:
        keys = [f.alias or n for n, f in ExtraCable.model_fields.items()]
        allowed = f"records: from, to, and {', '.join(keys[2:])}"
    return {"name": name, "section": section,
            "type": "records" if records else kind.__name__ if kind is not None else
            (("str or unset" if info.default is None else "str") if choices else "float or unset"),
            "unit": unit, "default": info.default, "allowed": allowed or "any",
            "bounds": _bounds(info), "choices": choices, "description": description}


__all__ = ["describe"]
