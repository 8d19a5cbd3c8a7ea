"""The mean first-passage time of Monte Carlo runs: the censored maximum-likelihood estimate and its
exact Poisson interval (docs/model.md, "Stochastic stability"); the result either method gives
(:class:`MfptResult`, from :mod:`.mfpt` and :mod:`.mesh`) and the tolerance both integrate at.

With failures modelled as memoryless (a constant chance per step), M runs that took S steps in all
(censored runs included) and failed F times have the likelihood of a Poisson count F with mean
S / MFPT, so the maximum-likelihood MFPT is S / F, and the exact (Garwood) two-sided 95 % interval
of the Poisson mean gives the interval of the MFPT: ``[S / F_hi, S / F_lo]``, with ``F_lo, F_hi``
from the chi-square quantiles. Without a failure only the lower bound ``S / 3.689`` is known (3.689
is the 95 % upper limit for zero events, -ln 0.025).

Whether the failures are memoryless is checked, not assumed (:func:`hazard_change`): the
simulated steps are split in two halves of equal exposure, each run's steps up to a step m in the
first, those after it in the second; with a constant chance per step the second half's share of
the F failures is binomial, with the halves' exposures as its odds, and the ratio of the two
halves' chances per step follows with its exact (Clopper-Pearson) 95 % interval. Where that
interval excludes 1, S / F depends on the cap and is not the walker's MFPT: the default walker's
chance of failing depends on the phase between its two wheels' legs, which wanders like a random
walk (docs/mesh.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import binomtest, chi2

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


#: Failures below which :func:`hazard_change` tells nothing (its halves would hold a few each).
MIN_FAILURES_FOR_MEMORY = 10


def exposure_split(steps: np.ndarray) -> int:
    """The step m that splits the runs' simulated steps in halves of equal exposure: the smallest
    m with sum_i min(n_i, m) >= S / 2, n_i the runs' steps and S their sum."""
    n = np.sort(np.asarray(steps, dtype=np.int64))
    total = int(n.sum())
    lo, hi = 0, int(n[-1]) if n.size else 0
    while lo < hi:  # sum_i min(n_i, m) grows with m: bisect
        m = (lo + hi) // 2
        if 2 * int(np.minimum(n, m).sum()) >= total:
            hi = m
        else:
            lo = m + 1
    return lo


def hazard_change(steps: np.ndarray, failed: np.ndarray) -> dict[str, Any]:
    """Whether the runs' chance of failing per step changed over their steps (module docstring):
    ``hazard_ratio`` (the chance per step after step ``hazard_split_step`` over the chance before
    it; 1 for memoryless failures), its exact 95 % interval ``hazard_ratio_ci95`` (its upper end
    None where unbounded) and ``memoryless`` (False where the interval excludes 1). All None with
    fewer than MIN_FAILURES_FOR_MEMORY failures or no step after the split. ``steps``: each run's
    forward front steps (a run that fails at its n-th step took n); ``failed``: whether it
    failed."""
    steps = np.asarray(steps, dtype=np.int64)
    failed = np.asarray(failed, dtype=bool)
    none = {"hazard_ratio": None, "hazard_ratio_ci95": None, "hazard_split_step": None,
            "memoryless": None}
    total, failures = int(steps.sum()), int(failed.sum())
    if failures < MIN_FAILURES_FOR_MEMORY:
        return none
    m = exposure_split(steps)
    early = int(np.minimum(steps, m).sum())
    late = total - early
    if late == 0 or early == 0:
        return none
    after = int(np.sum(failed & (steps > m)))  # a failure at step n <= m is the first half's
    test = binomtest(after, failures, late / total)
    ci = test.proportion_ci(LEVEL, method="exact")

    def ratio(share: float) -> float | None:
        return None if share >= 1.0 else share / (1.0 - share) * early / late

    low, high = ratio(float(ci.low)), ratio(float(ci.high))
    return {"hazard_ratio": ratio(after / failures), "hazard_ratio_ci95": [low, high],
            "hazard_split_step": m,
            "memoryless": holds_one(low, high)}


def holds_one(low: float | None, high: float | None) -> bool:
    """Whether an interval of the hazard ratio holds 1 (an end None: unbounded), i.e. whether the
    failures may be memoryless."""
    return (low is None or low <= 1.0) and (high is None or high >= 1.0)


def memory_warnings(out: dict) -> list[str]:
    """The line that tells a Monte Carlo MFPT for what it is where its failures are not
    memoryless (:func:`hazard_change`): with censored runs S / F depends on the cap; without, it
    is the mean steps to failure, and only its Poisson interval rests on memoryless failures.
    ``out``: ``MfptResult.to_dict()`` (anything else gives none). :func:`.mfpt.mfpt` warns it
    (MemoryWarning), ``spinewalk mfpt`` prints it on stderr."""
    if out.get("method") != "mc" or out.get("memoryless") is not False:
        return []
    low, high = out["hazard_ratio_ci95"]
    ratio = out["hazard_ratio"]
    high_text = "unbounded" if high is None else f"{high:.3g}"
    ratio_text = "unbounded" if ratio is None else f"{ratio:.3g} times"
    censored = out["runs"] - out["failures"]
    head = (f"warning: the failures are not memoryless: the chance of failing per step after "
            f"step {out['hazard_split_step']} is {ratio_text} that before it (95 % interval "
            f"{low:.3g} .. {high_text}), ")
    if censored == 0:
        return [head + "but every run failed, so S / F is the mean number of steps to failure "
                       "from the start; its interval, which assumes memoryless failures, is "
                       "approximate (docs/how-to/rough-ground.md)"]
    return [head + f"so S / F depends on --max-steps; {censored} of the {out['runs']} runs "
                   f"reached it. With (almost) every run failing, S / F is the mean number of "
                   f"steps to failure from the start (docs/how-to/rough-ground.md)"]


class MemoryWarning(UserWarning):
    """A Monte Carlo MFPT whose failures are not memoryless (:func:`memory_warnings`)."""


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
    memory: dict[str, Any] = field(  # Monte Carlo: :func:`hazard_change` (no verdict: all None)
        default_factory=lambda: hazard_change([], []))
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
                **self.memory, "kernel_s": self.kernel_s,
                **self.tolerances}


def tolerances(config: Config) -> dict[str, float]:
    """The integrator's ``rtol`` and ``atol`` of ``config``'s Monte Carlo runs and mesh steps:
    its own where it sets either (``--set rtol=1e-10``), else :data:`MC_TOLERANCE` for both."""
    run = config.run
    if {"rtol", "atol"} & run.model_fields_set:
        return {"rtol": run.rtol, "atol": run.atol}
    return {"rtol": MC_TOLERANCE, "atol": MC_TOLERANCE}
