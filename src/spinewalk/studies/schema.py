"""What a sweep stores at each point: its variables, and the integer codes of outcome and cause.

The one place that defines the store's variables (:data:`VARIABLES`) and decodes its codes
(:func:`cause_message`, :func:`labels`). A file holds codes, never texts: the outcome is the
kernel's outcome code (``_kernel.layout``: WALKING = 0 .. DIVERGED = 5) or one of the sweep's own
(:data:`INVALID`, :data:`ERROR`); the cause is the kernel's cause code (``RawRun.cause``: -4 .. -1,
or the index of the guard that ended the run, ``G_*`` in ``_kernel/layout.py``) or one of the
sweep's own (:data:`CAUSE_INVALID`, :data:`CAUSE_ERROR`). A reworded message therefore never makes
a store unreadable.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from ..model.outcomes import Cause, Outcome
from ..model.params import ParameterError
from ..summary import SUMMARY_FIELDS

# ---- outcome codes ------------------------------------------------------------------------------

_KERNEL_OUTCOMES = sorted(Outcome, key=lambda o: o.code)
if [o.code for o in _KERNEL_OUTCOMES] != list(range(len(Outcome))):  # pragma: no cover
    raise ImportError("the kernel's outcome codes are no longer 0..n-1; update studies.schema")
#: Outcome names by code: the kernel's outcomes in their code order, then "invalid" (this point's
#: parameters are rejected, e.g. a >= kappa L when both are swept) and "error" (the run raised).
OUTCOMES: tuple[str, ...] = tuple(o.value for o in _KERNEL_OUTCOMES) + (
    "invalid", "error")
PENDING = -1  # outcome of a point not computed yet
WALKING = OUTCOMES.index("walking")
INVALID, ERROR = len(Outcome), len(Outcome) + 1

# ---- cause codes --------------------------------------------------------------------------------

#: The kernel's causes, code -> message, from the one enum of them (``spinewalk.model.outcomes``).
KERNEL_CAUSES: dict[int, str] = {int(c): c.message for c in Cause}
CAUSE_PENDING = -128  # not computed yet (int8's smallest: no kernel code comes near it)
CAUSE_INVALID = -100  # the point's parameters were rejected
CAUSE_ERROR = -101  # the run raised an exception
_SWEEP_CAUSES = {CAUSE_PENDING: "pending", CAUSE_INVALID: "invalid parameters",
                 CAUSE_ERROR: "exception in the run"}


def cause_message(code: int) -> str:
    """Why a run ended, in words, from its cause code: the one decoder of stored causes."""
    code = int(code)
    if code in _SWEEP_CAUSES:
        return _SWEEP_CAUSES[code]
    return KERNEL_CAUSES.get(code, f"guard {code}")


#: Every cause code a sweep can store (pending aside), ascending, with its message.
CAUSES: dict[int, str] = {c: cause_message(c) for c in sorted({*KERNEL_CAUSES, CAUSE_INVALID,
                                                                CAUSE_ERROR})}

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
    else Variable(f.name, f.dtype, f.fill, f.description, f.units) for f in SUMMARY_FIELDS)
DONE = Variable("done", "bool", False, "the point has been computed")
SUMMARY_NAMES = tuple(v.name for v in VARIABLES)
MEASURES = VARIABLES[2:]  # the numbers, after the two categorical codes


def _codes(name: str) -> dict[int, str]:
    """Code -> text of a categorical variable, pending first."""
    if name == "outcome":
        return {PENDING: "pending", **dict(enumerate(OUTCOMES))}
    if name == "cause":
        return {CAUSE_PENDING: "pending", **CAUSES}
    raise ParameterError(f"'{name}' is not a categorical sweep variable (outcome, cause)")


def var_attrs(var: Variable) -> dict[str, Any]:
    """A variable's attributes: description, units and, for the codes, CF flag_values /
    flag_meanings with the readable texts as ``labels`` (for people; never read back)."""
    attrs: dict[str, Any] = {"description": var.description}
    if var.units:
        attrs["units"] = var.units
    if var.name in ("outcome", "cause"):
        table = _codes(var.name)
        attrs["flag_values"] = list(table)
        attrs["flag_meanings"] = " ".join(re.sub(r"[^A-Za-z0-9]+", "_", t).strip("_")
                                          for t in table.values())
        attrs["labels"] = list(table.values())
    return attrs


def labels(var: xr.DataArray) -> xr.DataArray:
    """Decode a categorical variable (``outcome``, ``cause``) to its texts."""
    table = _codes(str(var.name))
    codes = np.asarray(var.values, dtype=int)
    texts = np.empty(codes.shape, dtype=object)
    for code in np.unique(codes):
        texts[codes == code] = table.get(int(code), f"code {int(code)}")
    return xr.DataArray(texts, dims=var.dims, coords=var.coords, name=var.name)
