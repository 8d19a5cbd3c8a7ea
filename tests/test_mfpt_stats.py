"""The MFPT estimate of Monte Carlo runs (spinewalk.analysis.mfpt_stats) against the definitions
it rests on: the exact Poisson limits are where the tail probabilities are 2.5 %, and S / F
maximises the likelihood of F failures in S memoryless steps."""

import math

import numpy as np
import pytest
from scipy.stats import poisson

from spinewalk.analysis.mfpt_stats import (
    ZERO_EVENTS_UPPER,
    exposure_split,
    hazard_change,
    memory_warnings,
    mfpt_estimate,
    poisson_limits,
)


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


# ---- whether the failures are memoryless (hazard_change) ----------------------------------------


def _geometric_runs(rng, hazard, runs, cap):
    """Runs with a constant chance ``hazard`` of failing per step, capped at ``cap`` steps: each
    run's steps (a failure at step n counts n) and whether it failed."""
    t = rng.geometric(hazard, runs)
    return np.minimum(t, cap), t <= cap


def test_the_split_halves_the_exposure():
    """m is the smallest step with sum_i min(n_i, m) >= S / 2 (checked by brute force)."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = rng.integers(1, 300, size=rng.integers(1, 40))
        m = exposure_split(n)
        assert 2 * np.minimum(n, m).sum() >= n.sum() > 2 * np.minimum(n, m - 1).sum()


@pytest.mark.parametrize("hazard, cap, runs", [(1 / 200, 1000, 200), (1 / 50, 1000, 100),
                                               (1 / 2000, 1000, 300), (1 / 500, 300, 400)])
def test_memoryless_runs_are_called_memoryless_at_the_interval_level(hazard, cap, runs):
    """With a constant chance per step the ratio of the halves' chances is 1, and its exact 95 %
    interval covers 1 in at least 95 % of data sets (Clopper-Pearson is conservative). Over 300
    data sets the share that covers it has a standard deviation of 1.3 %: 0.91 is three below."""
    rng = np.random.default_rng(11)
    calls = [hazard_change(*_geometric_runs(rng, hazard, runs, cap))["memoryless"]
             for _ in range(300)]
    assert None not in calls
    assert np.mean(calls) >= 0.91


def test_a_mixture_of_walkers_is_not_memoryless():
    """Half the runs fail with chance 1/50 per step, half with 1/1000: the fragile ones go
    first, so the chance per step falls (a mixture of geometric laws has a decreasing hazard).
    After the split (about step 350) nearly only the sturdy ones are left: the ratio is near
    (1/1000) / (the early mixture's), about 0.25, far from 1 for 1100 failures."""
    rng = np.random.default_rng(5)
    s1, f1 = _geometric_runs(rng, 1 / 50, 1000, 1000)
    s2, f2 = _geometric_runs(rng, 1 / 1000, 1000, 1000)
    out = hazard_change(np.r_[s1, s2], np.r_[f1, f2])
    assert out["memoryless"] is False
    low, high = out["hazard_ratio_ci95"]
    assert low < out["hazard_ratio"] < high < 0.5


def test_a_known_change_of_hazard_is_measured():
    """The chance per step triples at step 1000 (1e-4, then 3e-4) in runs capped at 2000. The
    survivors' exposure is exp(-1e-4 n) per step up to 1000 (951 steps a run in all), then
    0.905 exp(-3e-4 (n - 1000)) (782 more): the halves meet near step 907, and the later half
    holds 93 steps at 1e-4 among its 866, so its chance is 2.8e-4 and the ratio 2.8. About
    7000 failures give that to 3 %."""
    rng = np.random.default_rng(8)
    t1 = rng.geometric(1e-4, 20_000)
    t2 = 1000 + rng.geometric(3e-4, 20_000)
    t = np.where(t1 <= 1000, t1, t2)
    out = hazard_change(np.minimum(t, 2000), t <= 2000)
    assert 890 <= out["hazard_split_step"] <= 925
    assert 2.6 < out["hazard_ratio"] < 3.0 and out["memoryless"] is False


def test_too_few_failures_tell_nothing():
    """Below MIN_FAILURES_FOR_MEMORY failures the check gives no verdict (None), and a result
    without one warns nothing."""
    out = hazard_change(np.array([5, 1000, 1000]), np.array([True, False, False]))
    assert set(out.values()) == {None}
    assert memory_warnings({"method": "mc", **out}) == []


def test_the_warning_names_the_ratio_and_the_censored_runs():
    """A not-memoryless result gets one line with its ratio, interval, split and censored runs."""
    rng = np.random.default_rng(5)
    s1, f1 = _geometric_runs(rng, 1 / 50, 100, 1000)
    s2, f2 = _geometric_runs(rng, 1 / 1000, 100, 1000)
    steps, failed = np.r_[s1, s2], np.r_[f1, f2]
    out = {"method": "mc", "runs": 200, "failures": int(failed.sum()),
           **hazard_change(steps, failed)}
    (line,) = memory_warnings(out)
    assert line.startswith("warning: the failures are not memoryless")
    assert f"after step {out['hazard_split_step']}" in line
    assert f"{200 - int(failed.sum())} of the 200 runs reached it" in line
    # With every run failed, S / F is the runs' mean steps to failure whatever the law: the
    # line says so, and that only the interval rests on memoryless failures.
    (line,) = memory_warnings({**out, "failures": 200})
    assert "every run failed, so S / F is the mean number of steps" in line
    assert "depends on --max-steps" not in line
