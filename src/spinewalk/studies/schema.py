"""What a sweep stores at each point: its variables, with outcome and cause as integer codes.

The one place that defines the store's variables (:data:`VARIABLES`) and their attributes
(:func:`var_attrs`). The codes themselves and their decoder (:func:`labels`,
:func:`cause_message`) are ``spinewalk.model.codes``' (the figures, below the studies, decode them
too), re-exported here for the store's readers.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from ..model.codes import (
    CAUSE_ERROR,
    CAUSE_INVALID,
    CAUSE_PENDING,
    CAUSES,
    ERROR,
    INVALID,
    KERNEL_CAUSES,
    OUTCOMES,
    PENDING,
    WALKING,
    cause_message,
    code_table,
    labels,
)
from ..summary import SUMMARY_FIELDS

# ---- the variables ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variable:
    """One variable of a sweep's Dataset: a summary field, how it is stored, what it means."""

    name: str
    dtype: str
    fill: Any
    description: str = ""
    units: str = ""


# The store's variables are the summary's fields (spinewalk.summary, the one schema), with the two
# categorical ones stored as codes whose "pending" fill is the store's own.
_STORE_CODES = {
    "outcome": (PENDING, "how the run ended (codes in flag_values, names in labels; -1 pending)"),
    "cause": (CAUSE_PENDING, "why the run ended: the kernel's cause code (the guard that fired, or "
                             "-1 reached t_end; texts in labels; -128 pending)"),
}
VARIABLES: tuple[Variable, ...] = tuple(
    Variable(f.name, f.dtype, *_STORE_CODES[f.name], units=f.units) if f.name in _STORE_CODES
    else Variable(f.name, f.dtype, f.fill, f.description, f.units) for f in SUMMARY_FIELDS
    if f.stored)
DONE = Variable("done", "bool", False, "the point has been computed")
SUMMARY_NAMES = tuple(v.name for v in VARIABLES)
MEASURES = VARIABLES[2:]  # the numbers, after the two categorical codes


def var_attrs(var: Variable) -> dict[str, Any]:
    """A variable's attributes: description, units and, for the codes, CF flag_values /
    flag_meanings with the readable texts as ``labels`` (for people; never read back)."""
    attrs: dict[str, Any] = {"description": var.description}
    if var.units:
        attrs["units"] = var.units
    if var.name in ("outcome", "cause"):
        table = code_table(var.name)
        attrs["flag_values"] = list(table)
        attrs["flag_meanings"] = " ".join(re.sub(r"[^A-Za-z0-9]+", "_", t).strip("_")
                                          for t in table.values())
        attrs["labels"] = list(table.values())
    return attrs


__all__ = ["CAUSES", "CAUSE_ERROR", "CAUSE_INVALID", "CAUSE_PENDING", "DONE", "ERROR", "INVALID",
           "KERNEL_CAUSES", "MEASURES", "OUTCOMES", "PENDING", "SUMMARY_NAMES", "VARIABLES",
           "WALKING", "Variable", "cause_message", "labels", "var_attrs"]
