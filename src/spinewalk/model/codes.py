"""The integer codes that files hold for how a run ended and why, and their one decoder.

A file holds codes, never texts: the outcome is the kernel's outcome code (``_kernel.layout``:
WALKING = 0 .. DIVERGED = 5) or one of a sweep's own (:data:`INVALID`, :data:`ERROR`); the cause
is the kernel's cause code (``RawRun.cause``: -4 .. -1, or the index of the guard that ended the
run, ``G_*`` in ``_kernel/layout.py``) or one of a sweep's own (:data:`CAUSE_INVALID`,
:data:`CAUSE_ERROR`). A reworded message therefore never makes a store unreadable.

The codes live here, below the figures and the studies, because both read them: a study writes
them (``studies.schema``, the store's variables) and a figure of a study's Dataset decodes them
(:func:`labels`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .outcomes import Cause, Outcome
from .params import ParameterError

# ---- outcome codes ------------------------------------------------------------------------------

_KERNEL_OUTCOMES = sorted(Outcome, key=lambda o: o.code)
if [o.code for o in _KERNEL_OUTCOMES] != list(range(len(Outcome))):  # pragma: no cover
    raise ImportError("the kernel's outcome codes are no longer 0..n-1; update model.codes")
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

# ---- decoding -----------------------------------------------------------------------------------


def code_table(name: str) -> dict[int, str]:
    """Code -> text of a categorical variable (``outcome``, ``cause``), pending first."""
    if name == "outcome":
        return {PENDING: "pending", **dict(enumerate(OUTCOMES))}
    if name == "cause":
        return {CAUSE_PENDING: "pending", **CAUSES}
    raise ParameterError(f"'{name}' is not a categorical sweep variable (outcome, cause)")


def labels(var: xr.DataArray) -> xr.DataArray:
    """Decode a categorical variable (``outcome``, ``cause``) to its texts."""
    table = code_table(str(var.name))
    codes = np.asarray(var.values, dtype=int)
    texts = np.empty(codes.shape, dtype=object)
    for code in np.unique(codes):
        texts[codes == code] = table.get(int(code), f"code {int(code)}")
    return xr.DataArray(texts, dims=var.dims, coords=var.coords, name=var.name)


__all__ = ["CAUSES", "CAUSE_ERROR", "CAUSE_INVALID", "CAUSE_PENDING", "ERROR", "INVALID",
           "KERNEL_CAUSES", "OUTCOMES", "PENDING", "WALKING", "cause_message", "code_table",
           "labels"]
