"""The mean first-passage time of Monte Carlo runs: the censored maximum-likelihood estimate and its
exact Poisson interval (docs/model.md, "Stochastic stability"); the result either method gives
(:class:`MfptResult`, from :mod:`.mfpt` and :mod:`.mesh`) and the tolerance both integrate at.

With failures modelled as memoryless (a constant chance per step), M runs that took S steps in all
(censored runs included) and failed F times have the likelihood of a Poisson count F with mean
S / MFPT, so the maximum-likelihood MFPT is S / F, and the exact (Garwood) two-sided 95 % interval
of the Poisson mean gives the interval of the MFPT: ``[S / F_hi, S / F_lo]``, with ``F_lo, F_hi``
from the chi-square quantiles. Without a failure only the lower bound ``S / 3.689`` is known (3.689
is the 95 % upper limit for zero events, -ln 0.025).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import chi2

from ..model.params import Config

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


HISTOGRAM_BINS = 20
#: The integrator's tolerance (rtol = atol) of the Monte Carlo runs and the mesh's steps, unless
#: the configuration sets rtol or atol itself. A failure is a property of the terrain, not of the
#: last digits: against the default 1e-10, a run's outcome and step count agree on all but the
#: odd run that stalls at the edge of standing still (where any perturbation decides), collapse
#: and fall times to ~0.1 ms, the MFPT to a small part of its interval (docs/model.md,
#: "Stochastic stability"; tests/test_terrain.py), at about half the cost of a step.
MC_TOLERANCE = 1e-6


@dataclass(frozen=True)
class MfptResult:
    """The MFPT of one walker on rough ground, in front steps."""

    method: str  # "mc" or "mesh"
    estimate: MfptEstimate | None  # Monte Carlo: the censored estimate
    runs: int = 0
    max_steps: int = 0
    modes: dict[str, int] = field(default_factory=dict)  # failure outcome -> runs
    causes: dict[str, int] = field(default_factory=dict)  # failure cause -> runs
    steps_to_failure: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=int))
    kernel_s: float = 0.0  # seconds spent simulating (start-up excluded)
    mesh: dict[str, Any] | None = None  # the mesh method's numbers (:mod:`.mesh`)
    tolerances: dict[str, float] = field(default_factory=dict)  # the runs' rtol and atol

    @property
    def mfpt_steps(self) -> float | None:
        if self.mesh is not None:
            return self.mesh["mfpt_steps"]
        return self.estimate.mfpt_steps

    def histogram(self, bins: int = HISTOGRAM_BINS) -> dict[str, list]:
        """Counts of the failed runs' steps to failure in ``bins`` equal bins over [0, max_steps]."""
        counts, edges = np.histogram(self.steps_to_failure, bins=bins,
                                     range=(0, max(self.max_steps, 1)))
        return {"edges": [float(e) for e in edges], "counts": [int(c) for c in counts]}

    def to_dict(self) -> dict[str, Any]:
        """One JSON-ready object (docs/reference/cli.md, ``spinewalk mfpt --json``)."""
        if self.mesh is not None:
            return {"method": self.method, **self.mesh, "kernel_s": self.kernel_s,
                    **self.tolerances}
        e = self.estimate
        return {"method": self.method, "mfpt_steps": e.mfpt_steps, "mfpt_lower": e.mfpt_lower,
                "ci95": list(e.ci95), "runs": self.runs, "max_steps": self.max_steps,
                "steps": e.steps, "failures": e.failures, "modes": dict(self.modes),
                "causes": dict(self.causes), "histogram": self.histogram(),
                "kernel_s": self.kernel_s, **self.tolerances}


def tolerances(config: Config) -> dict[str, float]:
    """The integrator's ``rtol`` and ``atol`` of ``config``'s Monte Carlo runs and mesh steps:
    its own where it sets either (``--set rtol=1e-10``), else :data:`MC_TOLERANCE` for both."""
    run = config.run
    if {"rtol", "atol"} & run.model_fields_set:
        return {"rtol": run.rtol, "atol": run.atol}
    return {"rtol": MC_TOLERANCE, "atol": MC_TOLERANCE}
