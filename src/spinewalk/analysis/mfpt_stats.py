"""The mean first-passage time of Monte Carlo runs: the censored maximum-likelihood estimate and its
exact Poisson interval (docs/model.md, "Stochastic stability").

With failures modelled as memoryless (a constant chance per step), M runs that took S steps in all
(censored runs included) and failed F times have the likelihood of a Poisson count F with mean
S / MFPT, so the maximum-likelihood MFPT is S / F, and the exact (Garwood) two-sided 95 % interval
of the Poisson mean gives the interval of the MFPT: ``[S / F_hi, S / F_lo]``, with ``F_lo, F_hi``
from the chi-square quantiles. Without a failure only the lower bound ``S / 3.689`` is known (3.689
is the 95 % upper limit for zero events, -ln 0.025).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scipy.stats import chi2

#: Two-sided confidence level of the interval.
LEVEL = 0.95
#: The upper 95 % limit of a Poisson mean after zero events: -ln(0.025).
ZERO_EVENTS_UPPER = -math.log((1 - LEVEL) / 2)


def poisson_limits(failures: int, level: float = LEVEL) -> tuple[float, float]:
    """The exact two-sided limits (F_lo, F_hi) of a Poisson mean after ``failures`` events:
    ``chi2.ppf(a/2, 2F) / 2`` and ``chi2.ppf(1 - a/2, 2F + 2) / 2`` with a = 1 - level (F_lo = 0
    for F = 0)."""
    if failures < 0:
        raise ValueError(f"failures must be >= 0; got {failures}")
    a = 1.0 - level
    lo = 0.0 if failures == 0 else float(chi2.ppf(a / 2, 2 * failures) / 2)
    hi = float(chi2.ppf(1 - a / 2, 2 * failures + 2) / 2)
    return lo, hi


@dataclass(frozen=True)
class MfptEstimate:
    """The MFPT of Monte Carlo runs, in steps."""

    steps: int  # S: the forward front steps of all runs, censored ones included
    failures: int  # F: the runs that ended in a failure
    mfpt_steps: float | None  # S / F; None without a failure
    mfpt_lower: float | None  # S / 3.689 without a failure, else None
    ci95: tuple[float, float | None]  # [S / F_hi, S / F_lo]; the upper end None when F = 0

    def to_dict(self) -> dict:
        return {"mfpt_steps": self.mfpt_steps, "mfpt_lower": self.mfpt_lower,
                "ci95": list(self.ci95), "steps": self.steps, "failures": self.failures}


def mfpt_estimate(steps: int, failures: int) -> MfptEstimate:
    """The censored maximum-likelihood MFPT from ``steps`` (all runs) and ``failures``."""
    steps, failures = int(steps), int(failures)
    if steps < 0 or failures < 0:
        raise ValueError(f"steps and failures must be >= 0; got {steps}, {failures}")
    lo, hi = poisson_limits(failures)
    if failures == 0:
        bound = steps / ZERO_EVENTS_UPPER
        return MfptEstimate(steps, 0, None, bound, (bound, None))
    return MfptEstimate(steps, failures, steps / failures, None, (steps / hi, steps / lo))
