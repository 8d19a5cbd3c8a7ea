"""Poincare map, limit cycles, Floquet multipliers, continuation, bifurcations (spinewalk.gait)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

import spinewalk as sw
from helpers import assert_png, png_size
from spinewalk.analysis import gait


@pytest.fixture(scope="module")
def default_cycle():
    return gait.limit_cycle()


@pytest.fixture(scope="module")
def pd_branch():
    """k = 1000 N/m, phi continued down from 0.05: an unstable period-1 cycle that regains
    stability through a period doubling near phi = 0.0481 (docs/gait.md)."""
    start = gait.limit_cycle(k=1000, phi=0.05)
    return gait.continuation(start, "phi", 0.046, max_points=40)


@pytest.mark.numerics
def test_section_state_round_trip():
    """section_of inverts section_state: the seven coordinates to 1e-15 and the gap to 1e-12 (rounding
    on O(1) m foot positions); the state is a valid stance start, and the rest state (theta_f = 0, not
    phi - pi/N) is refused as off the section."""
    config = sw.make_config()
    z = np.array([0.3, 1.4, -1.2, 2.0, 0.1, 2.2, -0.9])
    state = gait.section_state(z, 2.7, config)
    z2, gap = gait.section_of(state, config)
    np.testing.assert_allclose(z2, z, atol=1e-15)
    assert gap == pytest.approx(2.7, abs=1e-12)
    sw.geometry.check_start(state, config)
    with pytest.raises(sw.ParameterError, match="not on the section"):
        gait.section_of(sw.rest_state(config), config)


@pytest.mark.numerics
def test_default_cycle_matches_simulation(default_cycle):
    """Newton's fixed point and gap are where the 40 s default run settles (1e-8: NEWTON_TOL 1e-9 plus
    integration error). Speed, step period and spectral radius are regression pins from the code's own
    output at commit 1f38fb6; speed and period are reproduced by the independent bench/scipy_reference.py."""
    c = default_cycle
    traj = sw.simulate()
    last = traj.poincare()[-1]
    np.testing.assert_allclose(c.fixed_point, last[:7], atol=1e-8)
    assert c.gap_m == pytest.approx(last[7], abs=1e-12)
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6 (the default speed and step
    # period), which the independent bench/scipy_reference.py reproduces to 1e-12 (docs/model.md).
    assert c.speed_mps == pytest.approx(0.9087479276, abs=1e-8)
    assert c.step_period_s == pytest.approx(0.42111065208, abs=1e-9)
    assert c.stable and c.minimal_period == 1
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6.
    assert c.spectral_radius == pytest.approx(0.6182035, abs=1e-6)
    assert c.multiplier_error < 1e-6
    assert c.min_normal_force_N > 0
    d = c.to_dict()
    assert set(d["fixed_point"]) >= set(gait.SECTION_COORDS) | {"theta_f", "gap_m"}
    assert len(d["multipliers"]) == 7 and all(len(m) == 2 for m in d["multipliers"])
    assert d["stable"] is True


@pytest.mark.numerics
def test_fixed_point_is_a_fixed_point_of_plain_simulation(default_cycle):
    """Plain ``simulate`` from the cycle's state comes back to the fixed point at every front touchdown
    for 5 s, to 1e-8: the map's residual is <= NEWTON_TOL 1e-9, and the stable cycle (spectral radius
    0.62) keeps the drift below 1e-9 / (1 - 0.62)."""
    c = default_cycle
    traj = sw.simulate(c.config.replace(t_end=5.0, output_rate=0), state=c.state)
    sec = traj.poincare()
    np.testing.assert_allclose(sec[:, :7], np.tile(c.fixed_point, (len(sec), 1)), atol=1e-8)


def rimless_closed_form(config):
    """docs/model.md's plain rimless wheel with the rod mass at the hub (l_c = 0): m_eff = m + m_l."""
    w = config.walker
    M, R, I, a0, phi, g = w.m + w.m_l, w.R, w.I, w.alpha0, w.phi, w.g
    eps = (M * R**2 * math.cos(2 * a0) + I) / (M * R**2 + I)
    dE = 2 * M * g * R * math.sin(a0) * math.sin(phi)
    J = M * R**2 + I
    w_minus = math.sqrt(2 * dE / (1 - eps**2) / J)
    w_plus = eps * w_minus

    def rate(theta):  # energy: 1/2 J w^2 + M g R cos(theta) is constant in stance
        return math.sqrt(w_plus**2 + 2 * M * g * R * (math.cos(phi - a0) - math.cos(theta)) / J)

    period = quad(lambda th: 1 / rate(th), phi - a0, phi + a0, epsabs=1e-13, epsrel=1e-13)[0]
    return eps, w_plus, rate, period


@pytest.mark.numerics
def test_rimless_wheel_limit_matches_closed_form():
    """l_c = k = c = 0, wheels out of phase: the closed-form rimless wheel (docs/model.md, Known answers).
    Rate and step period to 1e-6, the agreement docs/validation.md states; the rods stay at
    rest; two multipliers eps^2 to 1e-9 (the variational Jacobian's integration error ~1e-10)."""
    config = sw.make_config(l_c=0.0, k=0.0, c=0.0)
    eps, w_plus, rate, period = rimless_closed_form(config)
    # Start the wheels out of phase, so that they never land together.
    start = sw.rest_state(config)
    q = start.q.copy()
    q[6] = -0.1
    c = gait.limit_cycle(config, guess=sw.State(q, start.qdot))
    fp = c.named_fixed_point
    assert fp["dtheta_f"] == pytest.approx(w_plus, abs=1e-6)
    # The rear wheel is on its own cycle at some phase: its rate matches the energy there.
    assert fp["dtheta_r"] == pytest.approx(rate(fp["theta_r"]), abs=1e-6)
    assert fp["dgamma_r"] == pytest.approx(0.0, abs=1e-9)
    assert fp["dgamma_f"] == pytest.approx(0.0, abs=1e-9)
    assert c.step_period_s == pytest.approx(period, abs=1e-6)
    # Two wheels, each with multiplier eps^2; five structurally neutral ones (rear phase, rods).
    # The variational Jacobian is exact up to the integration error (~1e-10): eps^2 to 1e-9.
    assert int(c.neutral.sum()) == 5
    np.testing.assert_allclose(np.sort(c.multipliers[~c.neutral].real), [eps**2] * 2, atol=1e-9)
    np.testing.assert_allclose(c.multipliers[c.neutral], 1.0, atol=gait.NEUTRAL_TOL)
    assert c.stable


@pytest.mark.numerics
def test_newton_converges_quadratically(default_cycle):
    """From a 1e-2 perturbation Newton converges quadratically (r_{k+1} <= 10 r_k^2, observed order
    1.7-3) back to the same fixed point (1e-8, ~10 NEWTON_TOL): the Jacobian it uses is the map's true
    derivative, as only an exact derivative gives order 2."""
    c = default_cycle
    z0 = c.fixed_point + 1e-2 * np.array([-1, -1, 1, 1, -1, 1, 1.0])
    c2 = gait.limit_cycle(guess=(z0, c.gap_m))
    r = np.array(c2.newton_residuals)
    assert len(r) >= 4 and r[-1] <= gait.NEWTON_TOL
    np.testing.assert_allclose(c2.fixed_point, c.fixed_point, atol=1e-8)
    # Quadratic: r_{k+1} <= C r_k^2 while the residual is above the noise floor (e.g. 3.8e-2,
    # 5.4e-3, 1.0e-5, 3.8e-10), the contraction r_{k+1}/r_k itself shrinking, and the observed
    # order log(r_{k+1}/r_k) / log(r_k/r_{k-1}) about 2 on average.
    for a, b in zip(r[:-1], r[1:]):
        if a > 1e-8:
            assert b <= 10 * a * a, r
    ratios = r[1:] / r[:-1]
    assert np.all(np.diff(ratios) < 0), r
    orders = [math.log(r[k + 1] / r[k]) / math.log(r[k] / r[k - 1])
              for k in range(1, len(r) - 1) if r[k + 1] > 1e-11]
    assert orders and 1.7 < np.mean(orders) < 3.0, (r, orders)


@pytest.mark.numerics
def test_multipliers_predict_decay_of_a_perturbation(default_cycle):
    """Plain runs from the fixed point + a 1e-6 perturbation follow J^k e0 for 12 steps to 1e-9 (the
    linearisation error is O(|e0|^2), the integrator's ~1e-10); a 1e-3 perturbation shrinks per step at
    the spectral radius, to 10 % (the complex dominant pair and smaller multipliers make it wobble)."""
    c = default_cycle
    rng = np.random.default_rng(4)
    e0 = rng.standard_normal(7)
    e0 *= 1e-6 / np.max(np.abs(e0))
    state = gait.section_state(c.fixed_point + e0, c.gap_m, c.config)
    sec = sw.simulate(c.config.replace(t_end=8.0, output_rate=0), state=state).poincare()
    e = sec[:12, :7] - c.fixed_point
    predicted = np.array([np.linalg.matrix_power(c.jacobian, k + 1) @ e0 for k in range(12)])
    np.testing.assert_allclose(e, predicted, atol=1e-3 * 1e-6)
    # Asymptotically the deviation shrinks by the spectral radius per step.
    big = gait.section_state(c.fixed_point + 1e3 * e0, c.gap_m, c.config)
    sec = sw.simulate(c.config.replace(t_end=15.0, output_rate=0), state=big).poincare()
    norms = np.linalg.norm(sec[:30, :7] - c.fixed_point, axis=1)
    rate = (norms[28] / norms[8]) ** (1 / 20) if norms[28] > 1e-13 else 0
    assert rate == pytest.approx(c.spectral_radius, rel=0.1)


def test_guess_that_does_not_walk_is_an_error():
    """With k = 50 N/m the guess run does not walk: limit_cycle raises a GaitError, which is a
    ParameterError (so the command line exits 2), instead of a cycle."""
    with pytest.raises(gait.GaitError, match="does not walk"):
        gait.limit_cycle(k=50)
    assert issubclass(gait.GaitError, sw.ParameterError)


@pytest.mark.numerics
def test_newton_failure_is_an_error(default_cycle):
    """One Newton iteration cannot bring a 1e-2 perturbation to NEWTON_TOL 1e-9 (it takes >= 4,
    test_newton_converges_quadratically): a GaitError "did not converge", not a wrong cycle."""
    c = default_cycle
    z0 = c.fixed_point + 1e-2 * np.array([-1, -1, 1, 1, -1, 1, 1.0])
    with pytest.raises(gait.GaitError, match="did not converge"):
        gait.limit_cycle(guess=(z0, c.gap_m), max_iter=1)


def test_unequal_steps_are_reported(default_cycle):
    """A map evaluation that does not reach the front wheel's next step is a GaitError, never a number.
    With the feet 0.3 m too far apart the front wheel rolls back (stalled at 6 ms); the unequal-steps
    error of the name ("the rear wheel took n steps") is not what this case reaches."""
    c = default_cycle
    rmap = gait.ReturnMap(c.config, c.gap_m + 0.3)  # feet 0.3 m too far apart: the front rolls back
    with pytest.raises(gait.GaitError):
        rmap(c.fixed_point)


def test_finds_unstable_cycle_that_simulation_does_not_show():
    """At k = 1000 N/m, phi = 0.05 Newton finds the period-1 cycle with a real multiplier below -1
    (docs/gait.md: -1.806; -1.5 is a loose bound), which plain simulation cannot settle on: its run is
    not period 1."""
    c = gait.limit_cycle(k=1000, phi=0.05)
    assert not c.stable
    assert c.multipliers[0].real < -1.5 and c.multipliers[0].imag == 0
    assert sw.simulate(k=1000, phi=0.05).gait_period != 1


@pytest.mark.numerics
@pytest.mark.slow
def test_continuation_through_a_fold():
    """The phi branch from 0.06 turns at one fold: a multiplier +1 to 1e-5 (where det(J - I) = 0 is
    located, within the Jacobian's error), no point below it, stable before and unstable after. The
    fold value 0.0505638 is a regression pin from the code's own output at commit 1f38fb6."""
    b = gait.continuation(gait.limit_cycle(k=1000, phi=0.06), "phi", 0.048, max_points=50)
    folds = [x for x in b.bifurcations if x.kind == "fold"]
    assert len(folds) == 1
    fold = folds[0]
    assert fold.critical.real == pytest.approx(1.0, abs=1e-5)
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6.
    assert fold.value == pytest.approx(0.0505638, abs=1e-6)
    # The branch turned: it reaches below the fold value only at the fold itself.
    assert min(b.values) >= fold.value - 1e-8
    i = fold.index
    assert b.stable[i - 1] and not b.stable[i + 1]


@pytest.mark.numerics
def test_neimark_sacker_detected():
    """Continued in c from 0.9 down, the default walker loses stability to a complex pair crossing the
    unit circle (|mu| = 1 to 1e-5, Im mu > 0.1). The bracket 0.84 < c < 0.86 around docs/gait.md's
    0.852628 is the code's own output, not an independent fact."""
    b = gait.continuation(gait.limit_cycle(c=0.9, t_end=80), "c", 0.8, max_points=60)
    ns = [x for x in b.bifurcations if x.kind == "neimark_sacker"]
    assert len(ns) == 1
    assert abs(ns[0].critical) == pytest.approx(1.0, abs=1e-5)
    assert abs(ns[0].critical.imag) > 0.1
    assert 0.84 < ns[0].value < 0.86


@pytest.mark.numerics
@pytest.mark.slow
def test_period_doubling_is_where_brute_force_splits(pd_branch):
    """Independent check: plain runs (brute force) split into period 2 where continuation puts the PD,
    and A^2 ~ (phi - phi_pd) (the flip's normal form) extrapolates to it within 3e-5, a third of the
    brute-force spacing (docs/gait.md: 0.048076 against 0.048084)."""
    pds = [x for x in pd_branch.bifurcations if x.kind == "period_doubling"]
    assert len(pds) == 1
    pd = pds[0]
    assert pd.critical.real == pytest.approx(-1.0, abs=1e-5)
    # Brute force, each run from where the previous ended, starting on the stable period-1
    # cycle below the PD: period 1 below it, period 2 above, and the split amplitude A grows as
    # sqrt(phi - phi_pd): extrapolating A^2 to zero gives the PD point.
    start = gait.limit_cycle(k=1000, phi=0.0477, guess=(pd.fixed_point, pd.gap_m))
    values = np.array([0.0477, 0.0484, 0.0485, 0.0486, 0.0487])
    bf = gait.brute_force("phi", values, dict(k=1000, t_end=60), start=start, follow=True,
                          n_last=10)
    assert bf.gait_periods == [1, 2, 2, 2, 2]
    amp2 = [(sec[-1, 5] - sec[-2, 5]) ** 2 for sec in bf.sections[1:]]
    slope, intercept = np.polyfit(values[1:], amp2, 1)
    assert -intercept / slope == pytest.approx(pd.value, abs=3e-5)
    assert values[0] < pd.value < values[1]


@pytest.mark.numerics
@pytest.mark.slow
def test_switch_to_the_doubled_branch(pd_branch):
    """The doubled branch starts at the PD point (1e-4: a step ds = 0.01 along the eigenvector moves
    the parameter of P^2's pitchfork by O(ds^2)) where period 1 is unstable; its stable period-2 cycle
    at phi = 0.0486 is what plain simulation repeats, to 1e-7 (NEWTON_TOL plus 5 s of integration)."""
    pd = next(x for x in pd_branch.bifurcations if x.kind == "period_doubling")
    b2 = gait.switch_at_period_doubling(pd_branch, pd, bounds=(0.046, 0.0486), max_points=20)
    assert b2.period == 2 and len(b2) >= 3
    assert b2.end_reason.startswith("reached the end of the range")
    # Born at the PD point, on the side where the period-1 cycle is unstable.
    assert b2.values[0] == pytest.approx(pd.value, abs=1e-4)
    assert all(v >= pd.value - 1e-6 for v in b2.values)
    split = b2.coordinate("dtheta_f")
    assert abs(split[-1, 0] - split[-1, 1]) > 0.02
    # The period-2 cycle at phi = 0.0486 is the one plain simulation settles on.
    c2 = b2.cycle(len(b2) - 1)
    assert c2.stable and c2.minimal_period == 2
    sec = sw.simulate(c2.config.replace(t_end=5.0), state=c2.state).poincare()[:, :7]
    np.testing.assert_allclose(sec[0::2], np.tile(c2.orbit[1], (len(sec[0::2]), 1)), atol=1e-7)
    np.testing.assert_allclose(sec[1::2], np.tile(c2.orbit[0], (len(sec[1::2]), 1)), atol=1e-7)


def test_continuation_parameter_errors():
    """N (an integer) cannot be continued; a decoupled walker (k = c = 0) has a family of cycles
    (neutral multipliers), not the isolated cycle continuation needs."""
    with pytest.raises(sw.ParameterError, match="cannot continue"):
        gait.continuation(None, "N", 10)
    with pytest.raises(gait.GaitError, match="isolated"):
        gait.continuation(sw.make_config(l_c=0.0, k=0.0, c=0.0), "phi", 0.12)


@pytest.mark.numerics
def test_mass_ratio_parameter():
    """mass_ratio is m / m_l (docs/gait.md, Continuation): 1 at the defaults, and 2 means
    m_l = 0.25 kg with m kept at 0.5 kg."""
    config = sw.make_config()
    assert gait.param_value(config, "mass_ratio") == pytest.approx(1.0)
    assert gait.with_param(config, "mass_ratio", 2.0).walker.m_l == pytest.approx(0.25)


@pytest.mark.numerics
def test_cli_gait_json_and_errors(tmp_path):
    """``gait --json`` gives the default cycle (speed: regression pin from the code's own output at commit
    1f38fb6, reproduced by bench/scipy_reference.py) and the multipliers' PNG; ``--period 2`` finds the
    period-1 cycle with its step period (1e-9, ~NEWTON_TOL); k = 50 exits 2."""
    import json

    from typer.testing import CliRunner

    from spinewalk.cli import app

    runner = CliRunner()
    plot = tmp_path / "mult.png"
    result = runner.invoke(app, ["gait", "--json", "--plot", str(plot)])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    assert set(d) >= {"fixed_point", "step_period_s", "speed_mps", "multipliers", "stable"}
    # Regression pin: value from spinewalk 0.1.0 at commit 1f38fb6 (the default speed and step
    # period), which the independent bench/scipy_reference.py reproduces to 1e-12 (docs/model.md).
    assert d["speed_mps"] == pytest.approx(0.9087479276, abs=1e-8)
    assert d["stable"] is True and all(len(m) == 2 for m in d["multipliers"])
    assert_png(plot, png_size((4.5, 4.5), 130))  # multipliers_figure's size and dpi
    result = runner.invoke(app, ["gait", "--json", "--period", "2"])
    assert result.exit_code == 0, result.output
    d2 = json.loads(result.stdout)
    assert d2["period"] == 2 and d2["minimal_period"] == 1
    assert d2["step_period_s"] == pytest.approx(d["step_period_s"], abs=1e-9)
    result = runner.invoke(app, ["gait", "--set", "k=50"])
    assert result.exit_code == 2 and "does not walk" in result.output
    result = runner.invoke(app, ["gait"])
    assert result.exit_code == 0 and "Floquet multipliers" in result.output


def test_cli_continue(tmp_path):
    """``continue phi`` at k = 1000 over 0.0482..0.0478 finds one bifurcation, the period doubling
    (docs/gait.md: at 0.0480837, inside the range), runs its 3 brute-force values and writes
    bifurcation_diagram's 9 x 4.5 in PNG; an integer parameter exits 2."""
    import json

    from typer.testing import CliRunner

    from spinewalk.cli import app

    runner = CliRunner()
    plot = tmp_path / "bif.png"
    result = runner.invoke(app, ["continue", "phi", "--to", "0.0478", "--set", "k=1000",
                                 "--set", "phi=0.0482", "--max-points", "12", "--brute", "3",
                                 "--plot", str(plot), "--json"])
    assert result.exit_code == 0, result.output
    d = json.loads(result.stdout)
    branch = d["branches"][0]
    assert [b["kind"] for b in branch["bifurcations"]] == ["period_doubling"]
    assert len(d["brute_force"]["values"]) == 3
    assert_png(plot, png_size((9, 4.5), 130))  # bifurcation_diagram's size and dpi
    result = runner.invoke(app, ["continue", "N", "--to", "10"])
    assert result.exit_code == 2 and "cannot continue" in result.output


@pytest.mark.numerics
def test_cli_gait_jacobian_option():
    """`gait --jacobian fd` gives the same cycle as the variational default: its spectral radius
    agrees to the finite differences' own error (~1e-8 on the default cycle, docs/gait.md), and
    the JSON says which method ran; an unknown method is refused with exit code 2."""
    import json

    from typer.testing import CliRunner

    from spinewalk.cli import app

    runner = CliRunner()
    var = json.loads(runner.invoke(app, ["gait", "--json"]).stdout)
    fd = json.loads(runner.invoke(app, ["gait", "--json", "--jacobian", "fd"]).stdout)
    assert var["spectral_radius"] == pytest.approx(fd["spectral_radius"], abs=1e-6)
    assert var["jacobian_method"] != fd["jacobian_method"]
    bad = runner.invoke(app, ["gait", "--jacobian", "adjoint"])
    assert bad.exit_code == 2 and "--jacobian must be one of" in bad.stderr


@pytest.mark.slow
def test_a_branch_that_lifts_a_foot_is_not_drawn_as_a_gait():
    """The level walker continued in phi from 0.04 down to 0.025 crosses the slope below which
    its stance feet stay down (normal force >= 0 from phi ~ 0.0326 down, measured with
    `spinewalk continue phi --to 0 --preset level-walker --set phi=0.1`). The diagram draws the
    points with a negative normal force pale grey, labelled as outside the model, and the rest in
    the branch's colour."""
    import matplotlib.colors as mcolors

    from spinewalk.analysis.continuation import continuation
    from spinewalk.model.presets import get_preset
    from spinewalk.plots.figures import bifurcation_diagram

    params = dict(get_preset("level-walker").params, phi=0.04)
    branch = continuation(params, "phi", 0.025, max_points=40)
    forces = np.asarray(branch.min_normal_forces)
    assert (forces < 0).any() and (forces >= 0).any()
    fig = bifurcation_diagram([branch])
    ax = fig.axes[0]
    grey = mcolors.to_rgba("0.75")
    drawn = [line for line in ax.lines if len(line.get_xdata()) == 2]
    pale = [line for line in drawn if mcolors.to_rgba(line.get_color()) == grey]
    lifted = {float(v) for v, f in zip(branch.values, forces) if f < 0}
    assert pale and len(pale) < len(drawn)
    assert all(set(map(float, line.get_xdata())) & lifted for line in pale)
    assert any("lifts off" in t.get_text() for t in ax.get_legend().get_texts())


@pytest.mark.numerics
@pytest.mark.slow
def test_continuation_in_a_controller_amplitude_follows_the_simulated_gait():
    """A cycle of the phase controller continues in a stroke amplitude (the level walker's
    bottom-cable A_bottom from 0.01158 down to 0.0105): at the branch's last point the cycle's
    speed is the speed a plain 40 s run from Eq. 22 settles to with that amplitude (a stable
    cycle attracts the run: spectral radius ~0.95, so after ~200 steps the run is within ~1e-5 of
    it; tolerance 1e-4 m/s)."""
    from spinewalk.analysis.continuation import continuation
    from spinewalk.model.presets import get_preset

    params = dict(get_preset("level-walker").params)
    branch = continuation(params, "A_bottom", 0.0105, max_points=12)
    end = float(branch.values[-1])
    assert end == pytest.approx(0.0105, abs=1e-9) and branch.stable[-1]
    run = sw.simulate(**dict(params, A_bottom=end), output_rate=0).summary()
    assert run["outcome"] == "walking"
    assert abs(run["speed_mps"] - branch.speed_mps[-1]) < 1e-4
