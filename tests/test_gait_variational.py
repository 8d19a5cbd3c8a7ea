"""The exact Jacobian of the return map (variational equations + saltation matrices) and the
section at simultaneous touchdowns (spinewalk.analysis.return_map, _kernel.variational)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

import spinewalk as sw
from helpers import fd_jacobian_bound
from spinewalk import _kernel as K
from spinewalk._kernel import variational as V
from spinewalk.analysis import gait
from spinewalk.model.packing import pack
from spinewalk.simulate import kernel_options

# A tension-only walker with a period-1 gait (the default shape collapses with slack cables).
TENSION_ONLY = dict(cable="tension_only", alpha=90, kappa=0.65, k=500)


def rimless(config):
    """docs/model.md's plain rimless wheel for l_c = 0: the rod's mass sits on the hub and the rod
    takes no impulse (M's rod column vanishes), so each wheel has mass M = m + m_l, hub inertia I,
    and angular momentum about the new foot gives eps = (M R^2 cos 2 alpha0 + I) / (M R^2 + I)."""
    w = config.walker
    M, R, I, a0, phi, g = w.m + w.m_l, w.R, w.I, w.alpha0, w.phi, w.g
    J = M * R ** 2 + I
    eps = (M * R ** 2 * math.cos(2 * a0) + I) / J
    dE = 2 * M * g * R * math.sin(a0) * math.sin(phi)
    w_plus = eps * math.sqrt(2 * dE / (1 - eps ** 2) / J)

    def rate(theta):
        return math.sqrt(w_plus ** 2 + 2 * M * g * R * (math.cos(phi - a0) - math.cos(theta)) / J)

    period = quad(lambda th: 1 / rate(th), phi - a0, phi + a0, epsabs=1e-14, epsrel=1e-13)[0]
    return eps, w_plus, period


@pytest.fixture(scope="module")
def default_cycle():
    return gait.limit_cycle()


@pytest.mark.numerics
def test_variational_jacobian_matches_central_differences(default_cycle):
    """Independent fact: central differences of the map (plain runs, no variational equations)
    converge to the true Jacobian, within their h^2 truncation plus the integrator's noise divided
    by h (``fd_jacobian_bound``: the map's error measured at every point against a map 1000 times
    tighter). At h = 1e-4 the truncation dominates (the bound is ~3 times the difference: J(h)'s
    error is a third of abs(J(h) - J(2h))); at h = 1e-5 both count. The bound is tight enough to
    mean something: 1e-4 of the Jacobian's largest entries."""
    c = default_cycle
    rmap = gait.ReturnMap(c.config, c.gap_m)
    for h in (1e-4, gait.FD_STEP):
        diff, bound = fd_jacobian_bound(rmap, c.fixed_point, c.jacobian, h, c.jacobian_error)
        assert diff <= bound, (h, diff, bound)
        assert bound < 1e-4 * np.max(np.abs(c.jacobian)), (h, bound)  # ~1e-5 of J at both h
    # The cycle and its spectral radius are those of the finite-difference computation.
    cf = gait.limit_cycle(jacobian="fd")
    np.testing.assert_allclose(c.fixed_point, cf.fixed_point, atol=1e-12)
    assert c.spectral_radius == pytest.approx(cf.spectral_radius, abs=1e-8)
    assert c.jacobian_method == "variational" and cf.jacobian_method == "fd"


@pytest.mark.numerics
def test_variational_jacobian_tension_only():
    """Tension-only cables: the variational Jacobian carries the saltation of every cable turning
    taut (the force jumps by c dD/dt); central differences agree within their own error
    (``fd_jacobian_bound``: truncation plus the integrator's noise over h, which at h = 1e-5 is
    larger than the truncation here: the locked laws' switches move the map by ~1e-9)."""
    c = gait.limit_cycle(sw.make_config(**TENSION_ONLY))
    rmap = gait.ReturnMap(c.config, c.gap_m)
    step, J = rmap.linearize(c.fixed_point)
    assert step.unlocated_switches == 0
    bounds = []
    for h in (1e-4, 1e-5):
        diff, bound = fd_jacobian_bound(rmap, c.fixed_point, J, h, c.jacobian_error)
        assert diff <= bound, (h, diff, bound)
        bounds.append(bound)
    # At h = 1e-4 the truncation dominates, and the check means something there: 2e-4 of J.
    assert bounds[0] < 1e-3 * np.max(np.abs(J)), bounds
    assert c.multiplier_error < 1e-8


@pytest.mark.numerics
def test_saltation_of_a_reset_against_differences_of_the_impact_map():
    """dR/dy of one touchdown (closed form in reset_jacobian) against central differences of the
    impact map itself (walker's impact_map, step 1e-6; its truncation error is ~1e-12)."""
    config = sw.make_config()
    p = pack(config)
    y = np.array([0.39, 1.3, -0.2, -1.1, 2.1, 0.4, 1.8, -0.7, 0.0])
    for half in (0, 1):
        D = V.reset_jacobian(y, p, half, 1)
        th, ga, om, nu = (2 * half, 2 * half + 1, 4 + 2 * half, 5 + 2 * half)
        for col, j in enumerate((th, ga, om, nu)):
            h = 1e-6
            outs = []
            for s in (1, -1):
                x = y.copy()
                x[j] += s * h
                r = K.impact_map(x[th], x[ga], x[om], x[nu], p, 1, half)
                outs.append(np.array([r[0], r[1], r[2]]))
            fd = (outs[0] - outs[1]) / (2 * h)
            np.testing.assert_allclose(D[[th, om, nu], j], fd, atol=1e-8, err_msg=f"{half} {col}")
        # The other half is untouched.
        other = [i for i in range(8) if i not in (th, om, nu)]
        np.testing.assert_array_equal(D[np.ix_(other, range(8))], np.eye(8)[other])


@pytest.mark.numerics
def test_flow_sensitivity_preserves_phase_volume():
    """Liouville: without damping and impacts the stance flow is Hamiltonian, so in (q, p = M q')
    its Jacobian has determinant 1, i.e. det Phi = det M(q(0)) / det M(q(t)) in (q, q') (M the
    4x4 stance inertia, block diagonal over the halves). Checks A = df/dy (complex steps)."""
    config = sw.make_config(c=0.0)
    p = pack(config)
    y0, feet = sw.rest_state(config).reduced()
    r = config.run
    out = V.flow_map(p, feet, y0, True, 1, 0.15, kernel_options(r, 10 ** 6), False, 0.0, 64)
    assert out.cause == K.EndCause.T_END  # reached t_end before any touchdown
    y1, Phi = out.y_final, out.Phi

    def det_m(y):
        w = config.walker
        out = 1.0
        for h in (K.REAR, K.FRONT):
            M = K.half_inertia(y[K.THETA[h]], y[K.GAMMA[h]], p, h)[2:, 2:]
            out *= np.linalg.det(M)
        assert w.lc > 0
        return out

    assert np.linalg.det(Phi) == pytest.approx(det_m(y0) / det_m(y1), rel=1e-8)
    assert abs(np.linalg.det(Phi) - 1.0) > 1e-3  # the check is not trivial


@pytest.mark.numerics
def test_symmetric_rimless_wheels_touching_down_together():
    """Two plain rimless wheels (l_c = k = c = 0) from the paper's symmetric start land at the same
    instants; the cycle is the closed form's, both wheels with the multiplier eps^2 to 1e-9."""
    config = sw.make_config(l_c=0.0, k=0.0, c=0.0)
    eps, w_plus, period = rimless(config)
    c = gait.limit_cycle(config)
    fp = c.named_fixed_point
    lo = config.walker.phi - config.walker.alpha0
    assert fp["theta_r"] == pytest.approx(lo, abs=1e-9)  # the rear landed with the front
    assert fp["dtheta_r"] == pytest.approx(w_plus, abs=1e-9)
    assert fp["dtheta_f"] == pytest.approx(w_plus, abs=1e-9)
    assert c.step_period_s == pytest.approx(period, abs=1e-8)
    assert int(c.neutral.sum()) == 5
    mu = np.sort(c.multipliers[~c.neutral].real)
    np.testing.assert_allclose(mu, [eps ** 2] * 2, atol=1e-9)
    # Finite differences now work too (the border rule makes the map continuous there).
    cf = gait.limit_cycle(config, jacobian="fd")
    np.testing.assert_allclose(np.sort(cf.multipliers[~cf.neutral].real), [eps ** 2] * 2,
                               atol=1e-6)


@pytest.mark.numerics
def test_cli_symmetric_rimless_wheels():
    """``spinewalk gait`` on the symmetric plain rimless wheels gives the closed form (docs/model.md,
    Known answers): step period to 1e-8 and both non-neutral multipliers eps^2 to 1e-9 (measured 2.4e-12
    and 3.3e-11, docs/gait.md)."""
    import json

    from typer.testing import CliRunner

    from spinewalk.cli import app

    result = CliRunner().invoke(app, ["gait", "--set", "l_c=0", "--set", "k=0", "--set", "c=0",
                                      "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    eps, _, period = rimless(sw.make_config(l_c=0.0, k=0.0, c=0.0))
    assert d["step_period_s"] == pytest.approx(period, abs=1e-8)
    mu = sorted(m[0] for m, n in zip(d["multipliers"], d["neutral"]) if not n)
    assert mu == pytest.approx([eps ** 2] * 2, abs=1e-9)


@pytest.mark.numerics
def test_in_phase_gait_of_the_coupled_walker():
    """With l_c = 0 and the spine at rest, both wheels rolling alike is an invariant motion of the
    coupled walker (hubs move together, the X keeps its shape, the cables their natural length,
    and the rods feel no gravity torque): a gait with simultaneous touchdowns whose section state,
    period and in-phase multiplier eps^2 are the rimless wheel's, here with k = 500, c = 5."""
    config = sw.make_config(l_c=0.0)
    eps, w_plus, period = rimless(config)
    c = gait.limit_cycle(config)
    fp = c.named_fixed_point
    w = config.walker
    alpha = math.radians(config.spine.alpha)
    assert fp["theta_r"] == pytest.approx(w.phi - w.alpha0, abs=1e-9)
    assert fp["dtheta_r"] == pytest.approx(w_plus, abs=1e-9)
    assert fp["dtheta_f"] == pytest.approx(w_plus, abs=1e-9)
    assert fp["gamma_r"] == pytest.approx(w.phi + alpha / 2, abs=1e-9)
    assert fp["gamma_f"] == pytest.approx(w.phi - alpha / 2, abs=1e-9)
    assert c.step_period_s == pytest.approx(period, abs=1e-8)
    assert not c.neutral.any()
    # The in-phase perturbation (both wheels' rates alike) stays in the invariant motion and
    # decays by eps^2 per step: an exact multiplier; the others belong to the spine.
    assert np.min(np.abs(c.multipliers - eps ** 2)) < 1e-9
    assert c.stable


def run_through(config, y0, feet, t_end, with_jacobian=True):
    """The run from y0 for t_end seconds through whatever touchdowns and switches come (it stops
    at t_end, not at a section): (y(t_end), Phi)."""
    r = config.run
    out = V.flow_map(pack(config), feet, y0, with_jacobian, 1000, t_end,
                     kernel_options(r, 10 ** 6), False, 0.0, 256)
    assert out.outcome == K.WALKING and out.cause == K.EndCause.T_END
    assert out.n_unlocated == 0 or not with_jacobian  # every switch located where Phi is used
    return out.y_final[:K.N_MECH], out.Phi, out.n_events


@pytest.mark.numerics
@pytest.mark.parametrize("params, t_end", [({}, 0.1), (TENSION_ONLY, 0.3)])
def test_saltation_through_events_against_differences_of_the_run(params, t_end):
    """Over a stretch with the rear wheel's touchdown in it (and, tension-only, cables turning
    taut and slack), Phi (flow sensitivities and saltation matrices) against central differences
    of the final state of plain runs (no variational equations). The runs for the differences use
    tolerances 1e-13 and event location to 1e-14 s, so that their noise (tolerance / h, and the
    location error times the force jump / h) stays below their h^2 truncation; the error of
    FD(h) is then a third of abs(FD(h) - FD(2h)), which bounds the difference."""
    cycle = gait.limit_cycle(sw.make_config(**params))
    y0, feet = cycle.state.reduced()
    y1, Phi, n_events = run_through(cycle.config, y0, feet, t_end)
    assert n_events >= 1  # the rear wheel's touchdown happened on the way
    tight = cycle.config.replace(rtol=1e-13, atol=1e-13, event_tol=1e-14)
    fd = {}
    for h in (1e-5, 2e-5):
        cols = []
        for j in range(8):
            e = np.zeros(9)
            e[j] = h
            plus = run_through(tight, y0 + e, feet, t_end, False)[0]
            minus = run_through(tight, y0 - e, feet, t_end, False)[0]
            cols.append((plus - minus) / (2 * h))
        fd[h] = np.column_stack(cols)
    err = float(np.max(np.abs(fd[1e-5] - fd[2e-5])))
    diff = float(np.max(np.abs(Phi - fd[1e-5])))
    assert diff <= err, (diff, err)


def test_section_state_dataclass(default_cycle):
    """SectionState names the coordinates and round-trips through the full state."""
    c = default_cycle
    s = c.section
    assert s.dtheta_f == c.fixed_point[5] and s.gap_m == c.gap_m
    back = gait.SectionState.of(s.state(c.config), c.config)
    np.testing.assert_allclose(back.z, s.z, atol=1e-15)
    assert back.gap_m == pytest.approx(s.gap_m, abs=1e-12)
    with pytest.raises(sw.ParameterError, match="7 coordinates"):
        gait.SectionState(np.zeros(6), 1.0)


def test_unknown_jacobian_method_is_an_error():
    """A Jacobian method other than "variational" or "fd" is a ParameterError that names it."""
    with pytest.raises(sw.ParameterError, match="unknown Jacobian method"):
        gait.limit_cycle(jacobian="exact")



def one_sided_jacobian(rmap, z, h, rear_first):
    """Second-order one-sided differences, each column on the side where the rear wheel lands
    before the front (``rear_first``) or after it (the border rule applied)."""
    f0 = rmap(z)
    cols = []
    for j in range(len(z)):
        for sign in (1.0, -1.0):
            e = np.zeros(len(z))
            e[j] = sign * h * max(1.0, abs(z[j]))
            a, b = rmap.step(z + e), rmap.step(z + 2 * e)
            if a.border_rule != rear_first and b.border_rule != rear_first:
                break
        else:
            raise AssertionError(f"no side of column {j} has the rear landing "
                                 f"{'first' if rear_first else 'second'}")
        cols.append((-3 * f0 + 4 * a.z_next - b.z_next) / (2 * e[j]))
    return np.column_stack(cols)


@pytest.mark.numerics
def test_in_phase_gait_is_a_corner_and_the_jacobian_its_rear_first_side():
    """At the damped in-phase gait (both touchdowns at one instant) the map is continuous but has a
    corner: which impact comes first changes the cable's damping force in between. The
    variational Jacobian is the rear-first side's: one-sided differences there agree with it to
    their noise (map noise ~1e-9 times the one-sided weights 8 / 2h = 4e4 at h = 1e-4), while the
    other side's differ by far more."""
    c = gait.limit_cycle(sw.make_config(l_c=0.0))
    rmap = gait.ReturnMap(c.config, c.gap_m)
    first = one_sided_jacobian(rmap, c.fixed_point, 1e-4, rear_first=True)
    second = one_sided_jacobian(rmap, c.fixed_point, 1e-4, rear_first=False)
    assert np.max(np.abs(first - c.jacobian)) < 5e-5
    assert np.max(np.abs(second - c.jacobian)) > 5e-4
