"""The gait sensitivity norm (spinewalk.analysis.sensitivity; docs/gait.md, "Gait sensitivity"):
the linearised return map's response to one front touchdown offset against the simulated bump."""

import json
import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_lyapunov

from spinewalk.analysis import gait, sensitivity

# Front steps of the simulated bump: the deviation decays by the spectral radius (0.62 for the
# default walker) per step, so after 60 steps it is ~1e-12 of its start, below the integrator's
# noise; the last step's indicators are then the settled response g_inf.
N_STEPS = 60
EPSILONS = (1e-4, 1e-5)


@pytest.fixture(scope="module")
def cycle():
    return gait.limit_cycle()


@pytest.fixture(scope="module")
def gsn(cycle):
    return sensitivity.gait_sensitivity(cycle=cycle)


@pytest.fixture(scope="module")
def simulated(cycle):
    """The simulated single-bump GSN at each epsilon, and at the smaller one also with the
    tolerances 1000 times tighter (its integration noise)."""
    out = {eps: sensitivity.simulated_gsn(cycle, eps, N_STEPS) for eps in EPSILONS}
    out["tight"] = sensitivity.simulated_gsn(cycle, EPSILONS[-1], N_STEPS,
                                             sensitivity.TIGHTER_REFERENCE)
    return out


def test_gsn_is_finite_and_positive_and_splits_into_its_parts(gsn):
    """The default walker's GSN is a finite positive number, and its two parts add in quadrature
    (the definition: GSN^2 = the period's sum + the step length's sum)."""
    assert math.isfinite(gsn.gsn) and gsn.gsn > 0
    assert gsn.gsn_period > 0 and gsn.gsn_step_length > 0
    assert gsn.gsn ** 2 == pytest.approx(gsn.gsn_period ** 2 + gsn.gsn_step_length ** 2,
                                         rel=1e-14)
    assert gsn.n_terms > 10


def test_the_sum_is_the_closed_form_of_its_infinite_series(gsn):
    """The truncated sum against the exact infinite sum: with d_1 = (I - P) B R and
    A_s = A - P, sum_n |C A_s^(n-1) d_1 / scale|^2 = d_1^T X d_1 with X the solution of the
    discrete Lyapunov equation X = A_s^T X A_s + C^T C / scale^2 (spectral radius of A_s < 1);
    the n = 0 term D R added. The stopping rule leaves out less than 1e-20 of the sum; the
    Lyapunov solver is accurate to ~1e-13 here (A_s well inside the unit circle)."""
    lin = gsn.linear
    R = 0.5
    P = sensitivity._projector(lin.A)
    assert np.max(np.abs(lin.A @ P - P)) < 1e-12 and np.max(np.abs(P @ P - P)) < 1e-12
    As = lin.A - P
    assert np.max(np.abs(np.linalg.eigvals(As))) < 1.0
    scale = np.array([lin.tau_s, lin.lambda_m])
    Cs = lin.C / scale[:, None]
    d1 = (np.eye(len(P)) - P) @ lin.B * R
    g_inf = Cs @ (P @ lin.B * R)
    for k, part in enumerate((gsn.gsn_period, gsn.gsn_step_length)):
        X = solve_discrete_lyapunov(As.T, np.outer(Cs[k], Cs[k]))
        exact = d1 @ X @ d1 + (lin.D[k] * R / scale[k] - g_inf[k]) ** 2
        assert part ** 2 == pytest.approx(exact, rel=1e-9)


@pytest.mark.numerics
def test_linear_gsn_matches_the_simulated_single_bump(gsn, simulated):
    """The linearised GSN against the GSN of a simulated bump (docs/gait.md).

    The simulated value is GSN + a epsilon + N(epsilon): the map's nonlinearity (first order in
    epsilon) and the integration noise over epsilon, N, measured as the change with 1000 times
    tighter tolerances. From the two epsilons a 9e-5 = s(1e-4) - s(1e-5) - N(1e-4) + N(1e-5), so
    |GSN - s(1e-5)| <= (|s(1e-4) - s(1e-5)| + 1.1 |N|) / 9 + |N| (N at 1e-4 is a tenth of N at
    1e-5), and the linear GSN has its own error, bounded by three times its change when the
    finite-difference step is doubled (the truncation estimate's factor of
    tests/helpers.py::fd_jacobian_bound). The bound taken doubles the first two terms. It must
    also be tight: below 1 % of the GSN, so that the check can fail."""
    s4, s5 = simulated[1e-4][0], simulated[1e-5][0]
    noise = abs(s5 - simulated["tight"][0])
    bound = 2 * ((abs(s4 - s5) + 1.1 * noise) / 9 + noise) + 3 * gsn.gsn_fd_change
    assert abs(gsn.gsn - s5) <= bound, (gsn.gsn, s4, s5, noise, gsn.gsn_fd_change)
    assert bound < 1e-2 * gsn.gsn
    for k, part in enumerate((gsn.gsn_period, gsn.gsn_step_length)):
        p4, p5 = simulated[1e-4][1 + k], simulated[1e-5][1 + k]
        p_noise = abs(p5 - simulated["tight"][1 + k])
        p_bound = 2 * ((abs(p4 - p5) + 1.1 * p_noise) / 9 + p_noise) + 3 * gsn.gsn_fd_change
        assert abs(part - p5) <= p_bound, (k, part, p4, p5, p_noise)


@pytest.mark.numerics
def test_response_step_by_step_and_its_limit_match_the_simulation(gsn, simulated):
    """n = 0 is the step that ends on the bump, in both: the linear response g_n / epsilon
    follows the simulated one step by step, and its limit g_inf (P's projection onto the gap's
    direction) is the simulated run's settled response. Tolerance per term: the simulated
    values' nonlinearity (their change between epsilon = 1e-4 and 1e-5) plus their noise (the
    change at tighter tolerances), doubled, plus 1e-5 (the linear model's finite-difference
    error, ~1e-6 per entry by its bound, times the response's size ~1)."""
    g4, g5, gt = simulated[1e-4][3], simulated[1e-5][3], simulated["tight"][3]
    n = min(len(gsn.response), N_STEPS)
    lin = np.vstack([gsn.response[:n], np.repeat(gsn.g_inf[None, :], N_STEPS - n, axis=0)])
    tol = 2 * (np.abs(g4 - g5) + np.abs(g5 - gt)) + 1e-5
    assert np.all(np.abs(lin - g5) <= tol), np.max(np.abs(lin - g5) - tol)
    # The bump shortens step 0 (the front lands early on the raised line), by far more than the
    # tolerance: the steps are not off by one.
    assert g5[0, 0] < -100 * tol[0, 0]
    assert np.all(np.abs(gsn.g_inf - g5[-1]) <= tol[-1]), (gsn.g_inf, g5[-1])


@pytest.mark.numerics
def test_the_bump_moves_the_gap_only_at_second_order(gsn, simulated):
    """Each touchdown on the plain slope moves a foot by a chord along the slope, and a chord's
    projection on the slope is stationary in its angle: a bump of epsilon R changes the foot gap
    by O(epsilon^2) only. So the linear model's limit g_inf is 0 (to its finite-difference
    error, bound ``fd_error`` per entry, times the response's size ~10), and the simulated
    settled response of the step period over epsilon grows as epsilon: ten times at ten times
    the bump (to 2 %: the third-order term, ~1e-3 relative at 1e-4, and the noise at 1e-5, the
    change at tighter tolerances, ~1e-8 against the settled 1e-5: under 1 %). Every cycle of
    the family has the same midpoint step length (the step length 2 R sin(pi/N)), so that part
    settles to 0."""
    assert np.all(np.abs(gsn.g_inf) <= 10 * gsn.linear.fd_error)
    s4, s5 = simulated[1e-4][3][-1], simulated[1e-5][3][-1]
    assert s4[0] / s5[0] == pytest.approx(10.0, rel=0.02)
    assert abs(s5[0]) > 1e2 * abs(s5[0] - simulated["tight"][3][-1, 0])
    assert abs(s4[1]) < 1e-8 and abs(s5[1]) < 1e-8


def test_unstable_cycle_has_no_finite_gsn():
    """An unstable cycle (k = 1000 N/m, phi = 0.05: multiplier -1.806, docs/gait.md) has an
    infinite GSN: one clear error, not a number."""
    unstable = gait.limit_cycle(k=1000, phi=0.05)
    assert not unstable.stable
    with pytest.raises(gait.GaitError, match="not stable"):
        sensitivity.gait_sensitivity(cycle=unstable)


def test_cli_gait_json_reports_the_gsn(gsn):
    """``spinewalk gait --json`` carries gsn, gsn_period and gsn_step_length: the same numbers
    as the Python function (the same deterministic computation)."""
    from typer.testing import CliRunner

    from spinewalk.cli import app

    result = CliRunner().invoke(app, ["gait", "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert d["gsn"] == pytest.approx(gsn.gsn, rel=1e-12)
    assert d["gsn_period"] == pytest.approx(gsn.gsn_period, rel=1e-12)
    assert d["gsn_step_length"] == pytest.approx(gsn.gsn_step_length, rel=1e-12)
