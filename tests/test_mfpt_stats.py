"""The MFPT estimate of Monte Carlo runs (spinewalk.analysis.mfpt_stats) against the definitions
it rests on: the exact Poisson limits are where the tail probabilities are 2.5 %, and S / F
maximises the likelihood of F failures in S memoryless steps."""

import math

import numpy as np
import pytest
from scipy.stats import poisson

from spinewalk.analysis.mfpt_stats import ZERO_EVENTS_UPPER, mfpt_estimate, poisson_limits


@pytest.mark.parametrize("failures", [1, 2, 5, 10, 37, 400])
def test_poisson_limits_are_where_the_tails_hold_two_and_a_half_percent(failures):
    """Garwood's interval: P(X >= F | F_lo) = 0.025 and P(X <= F | F_hi) = 0.025 (scipy.stats'
    Poisson distribution, not the chi-square quantiles the code uses)."""
    lo, hi = poisson_limits(failures)
    assert lo < failures < hi
    assert poisson.sf(failures - 1, lo) == pytest.approx(0.025, rel=1e-9)
    assert poisson.cdf(failures, hi) == pytest.approx(0.025, rel=1e-9)


def test_zero_failures_give_the_lower_bound_only():
    """With F = 0 the Poisson upper limit is -ln 0.025 = 3.689 (P(X = 0 | 3.689) = 0.025), and the
    MFPT is known only from below: S / 3.689."""
    assert ZERO_EVENTS_UPPER == pytest.approx(3.689, abs=5e-4)
    assert poisson.pmf(0, ZERO_EVENTS_UPPER) == pytest.approx(0.025, rel=1e-12)
    assert poisson_limits(0) == (0.0, pytest.approx(ZERO_EVENTS_UPPER, rel=1e-12))
    est = mfpt_estimate(10_000, 0)
    assert est.mfpt_steps is None and est.mfpt_lower == pytest.approx(10_000 / 3.689, rel=2e-4)
    assert est.ci95 == (est.mfpt_lower, None)


def test_the_estimate_maximises_the_likelihood_and_its_interval_brackets_it():
    """S / F maximises the log-likelihood F ln(S / m) - S / m of F failures at an MFPT m; the
    interval is [S / F_hi, S / F_lo] around it."""
    S, F = 12_345, 17
    est = mfpt_estimate(S, F)
    m = np.linspace(0.5, 1.5, 2001) * S / F
    loglik = F * np.log(S / m) - S / m
    assert m[np.argmax(loglik)] == pytest.approx(est.mfpt_steps, rel=1e-3)
    lo, hi = poisson_limits(F)
    assert est.ci95 == (pytest.approx(S / hi), pytest.approx(S / lo))
    assert est.ci95[0] < est.mfpt_steps < est.ci95[1] and est.mfpt_lower is None
    assert est.to_dict()["ci95"] == list(est.ci95)


def test_bad_counts_are_refused():
    with pytest.raises(ValueError, match="failures"):
        poisson_limits(-1)
    with pytest.raises(ValueError, match="steps and failures"):
        mfpt_estimate(-3, 1)
    assert math.isfinite(mfpt_estimate(3, 3).ci95[1])
