"""The mesh method's parts (spinewalk.analysis.mesh) against independent facts: the quantized
draws keep the normal's mass, mean and variance; a chain of one-step transitions from touchdown
to touchdown retraces a simulated run on the step terrain; the chain's solution is the closed form
of a small absorbing chain; the metric and the risk fit recover known maps; the mesh's MFPT
agrees with Monte Carlo's at two roughness levels; and bad requests are refused."""

import math
import warnings

import numpy as np
import pytest
from scipy.sparse import csr_matrix

from spinewalk import _kernel as K
from spinewalk import make_config, simulate
from spinewalk.analysis import mesh as M
from spinewalk.analysis.mfpt import mfpt
from spinewalk.analysis.mfpt_stats import MemoryWarning
from spinewalk.model.geometry import rest_state
from spinewalk.model.packing import pack, start_vector
from spinewalk.model.params import ParameterError
from spinewalk.model.terrain import step_offsets


@pytest.mark.parametrize("levels", [5, 7, 11, 21])
def test_quantized_draws_keep_the_normals_mass_mean_and_variance(levels):
    """Bin masses are the normal's (they sum to 1, symmetric), the values' mean is 0 and their
    variance 1: the quantized terrain is as rough as the one it stands for."""
    z, p = M.quantized_normal(levels)
    assert len(z) == len(p) == levels
    assert p.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.allclose(p, p[::-1], atol=1e-15) and np.allclose(z, -z[::-1], atol=1e-14)
    assert float(np.sum(p * z)) == pytest.approx(0.0, abs=1e-14)
    assert float(np.sum(p * z * z)) == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(z) > 0)


def test_too_few_levels_are_refused():
    with pytest.raises(ParameterError, match="at least 5 levels"):
        M.quantized_normal(3)


@pytest.mark.numerics
def test_one_step_transitions_retrace_a_simulated_run_on_the_step_terrain():
    """From the start, one front step at a time, each with the offsets the run met (the front's
    k-th draw, the rear's pending one carried in the state, the rear's next two draws drawn at
    its touchdowns in the step), the transitions land where the whole run's front touchdowns
    did. Each transition restarts
    the integrator at the touchdown, so the two differ by the integrator's error, a few rtol
    (1e-10) over a step: 1e-7 leaves room on any CPU while a wrong offset or stall clock moves
    the state by 1e-3 or more."""
    sigma, seed = 0.03, 5
    config = make_config(terrain="steps", terrain_sigma=sigma, terrain_seed=seed,
                         max_steps_front=12, t_end=30, output_rate=0.0)
    run = simulate(config)
    ev = run.raw.events
    fronts = ev[(ev[:, K.EV_WHEEL] == K.FRONT) & (ev[:, K.EV_DIR] == K.FORWARD)]
    assert len(fronts) == 12
    rear_draws = step_offsets(sigma, seed, 0, 100)
    front_draws = step_offsets(sigma, seed, 1, 100)
    start = rest_state(config)
    y = start_vector(config, start)
    data = np.array(pack(config, start).data)
    data[K.D_LAST_STEP + K.REAR] = 0.0
    data[K.D_NEXT[K.REAR]] = rear_draws[0]
    used = 0  # the rear's forward touchdowns so far
    twice = 0
    for k, record in enumerate(fronts):
        outcome, cause, _, y_out, d_out, n_rear = M.front_steps(
            config, y[None], data[None], np.array([front_draws[k]]),
            np.array([[rear_draws[used + 1], rear_draws[used + 2]]]))
        assert outcome[0] == K.WALKING and cause[0] == K.EndCause.FRONT_STEPS.value
        n = int(n_rear[0])
        twice += n >= 2
        y, data = y_out[0], d_out[0]
        assert data[K.D_NEXT[K.REAR]] == rear_draws[used + n]  # drawn in the step
        used += n
        assert np.max(np.abs(y[:K.N_MECH] - record[K.EV_Y_AFTER_COLS][:K.N_MECH])) < 1e-7
        assert np.allclose(data[:4], record[K.EV_FEET_AFTER_COLS], atol=1e-7)
    assert twice >= 1  # the second rear touchdown's draw was exercised


def test_the_chain_solution_is_a_small_absorbing_chains_closed_form():
    """Two transient states, a -> b w.p. 0.5 (else absorbed), b -> a w.p. 0.8, b -> b w.p. 0.1:
    lambda_2 is the largest eigenvalue of Q, the expected visits are (I - Q)^-1 1, the start
    distribution's average of them the steps from the start."""
    chain = M.Chain(points=2, rows=[(np.array([0, 1, 1]), np.array([1, 0, 1]),
                                     np.array([0.5, 0.8, 0.1]))],
                    initial=(np.array([0, 1]), np.array([0.3, 0.6])))
    Q = np.array([[0.0, 0.5], [0.8, 0.1]])
    out = M.solve(chain)
    lam = max(abs(np.linalg.eigvals(Q)))
    visits = np.linalg.solve(np.eye(2) - Q, np.ones(2))
    assert out["lambda2"] == pytest.approx(lam, rel=1e-12)
    assert out["mfpt_stationary"] == pytest.approx(1 / (1 - lam), rel=1e-12)
    assert out["mfpt_steps"] == pytest.approx(0.3 * visits[0] + 0.6 * visits[1], rel=1e-12)
    assert isinstance(chain.matrix(), csr_matrix)


def _metastable(n: int, eps: float, seed: int = 0, reach: int | None = None):
    """Q = (1 - eps) P with P a random sparse row-stochastic matrix (8 successors per state,
    anywhere, or within ``reach`` of the state on a ring, as a mesh's near neighbours): since
    P 1 = 1, (I - Q)^-1 1 = sum_k (1 - eps)^k 1 = 1 / eps from every state, exactly."""
    from scipy.sparse import csr_matrix

    rng = np.random.default_rng(seed)
    if reach is None:
        cols = rng.integers(0, n, size=(n, 8))
    else:
        cols = (np.arange(n)[:, None] + rng.integers(-reach, reach + 1, size=(n, 8))) % n
    w = rng.random((n, 8))
    w /= w.sum(axis=1, keepdims=True)
    return csr_matrix(((1 - eps) * w.ravel(), (np.repeat(np.arange(n), 8), cols.ravel())),
                      shape=(n, n))


@pytest.mark.parametrize("eps", [1e-2, 1e-5, 1e-7])
def test_large_chains_visits_are_the_closed_form_of_a_uniform_leak(eps):
    """Above the direct solver's size, the expected visits of a chain that leaks eps from every
    state are 1 / eps everywhere (up to 1e7 steps: a metastable chain, I - Q nearly singular).
    GMRES stops at a relative residual of 1e-12, or where that is below what double precision
    allows, at 100 u max|x| = 100 u / eps; the error along the slow direction is the residual
    over eps, relative to the solution's 1 / eps about the residual itself: checked to
    max(1e-9, 1e4 u / eps), a hundredfold margin over either."""
    u = np.finfo(float).eps
    x = M.expected_visits(_metastable(6000, eps))
    assert np.allclose(x, 1 / eps, rtol=max(1e-9, 1e4 * u / eps), atol=0)


def test_the_preconditioned_fallback_gives_the_same_closed_form():
    """The incomplete-LU-preconditioned GMRES (used where the plain one does not converge)
    solves a chain of near neighbours on a ring (where the incomplete LU is cheap) to the
    closed form, to the same 1e-9."""
    from scipy.sparse import identity
    from scipy.sparse.linalg import spilu

    eps = 1e-4
    A = (identity(6000, format="csc") - _metastable(6000, eps, seed=1, reach=4).tocsc()).tocsc()
    x = M.gmres_visits(A, np.ones(6000), spilu(A, drop_tol=1e-7, fill_factor=20), 1e-12, 3)
    assert x is not None and np.allclose(x, 1 / eps, rtol=1e-9, atol=0)


def test_a_chain_that_can_walk_forever_has_an_infinite_mfpt_not_a_singular_solve():
    """Point 1 keeps to itself with probability 1 (a class that never fails): from it, and from
    points 0 and 2 that reach it, the expected steps are infinite, and I - Q is singular, so a
    plain solve would print a huge finite number. Without the way into it (0 -> 0 instead of
    0 -> 1) the start (point 2) has the closed form 1 + 0.9 * 1 / (1 - 0.5) = 2.8 steps, while
    the stationary MFPT (of a walker that has forgotten its start, possibly in point 1) stays
    infinite."""
    into = M.Chain(points=3, rows=[(np.array([0, 1, 2]), np.array([1, 1, 0]),
                                    np.array([0.5, 1.0, 0.9]))],
                   initial=(np.array([2]), np.array([1.0])))
    out = M.solve(into)
    assert out["mfpt_steps"] == math.inf and out["mfpt_stationary"] == math.inf
    assert not np.any(M.fails_surely(into.matrix()))
    apart = M.Chain(points=3, rows=[(np.array([0, 1, 2]), np.array([0, 1, 0]),
                                     np.array([0.5, 1.0, 0.9]))],
                    initial=(np.array([2]), np.array([1.0])))
    out = M.solve(apart)
    assert out["mfpt_steps"] == pytest.approx(2.8, rel=1e-12)
    assert out["mfpt_stationary"] == math.inf
    assert list(M.fails_surely(apart.matrix())) == [True, False, True]


def test_the_mesh_refuses_what_it_cannot_mesh():
    with pytest.raises(ParameterError, match="step terrain"):
        M.mesh_mfpt(make_config(terrain_sigma=0.03))
    with pytest.raises(ParameterError, match="step terrain"):
        M.mesh_mfpt(make_config(terrain="steps"))
    with pytest.raises(ParameterError, match="passive spine"):
        M.mesh_mfpt(make_config(terrain="steps", terrain_sigma=0.03, controller="phase",
                                A_top=0.005))
    with pytest.raises(ParameterError, match="radius > 0"):
        M.mesh_mfpt(make_config(terrain="steps", terrain_sigma=0.03), radius=-1.0)
    with pytest.raises(ParameterError, match="samples // coarse"):
        M.mesh_mfpt(make_config(terrain="steps", terrain_sigma=0.03), samples=50)
    assert math.isfinite(M.Z_MAX)


def test_the_metric_weighs_a_difference_by_what_the_linear_map_keeps_of_it():
    """Samples of x_next = A x with A = diag(0.9, 0) (plus a constant): a difference in the first
    coordinate lives on (its metric weight sqrt(sum_k 0.9^(2k)), the strongest: 1 after
    scaling), one in the second is forgotten in one step (weight 0). Least squares on exact
    data: to rounding (1e-12)."""
    rng = np.random.default_rng(0)
    x = rng.standard_normal((200, 2))
    x_next = x @ np.diag([0.9, 0.0]).T + 0.3
    T = M.fit_metric(x, x_next, np.arange(200), np.full(200, 0.5))
    G = T.T @ T
    np.testing.assert_allclose(G, np.diag([1.0, 0.0]), atol=1e-12)


def test_the_risk_fit_recovers_a_quadratic_log_odds():
    """Failure probabilities whose log-odds are a quadratic of the state come back exactly from
    the fit (least squares on exact data: to 1e-9 in the log-odds), and the prediction is held
    within the floor's range."""
    rng = np.random.default_rng(1)
    x = rng.standard_normal((300, 3))
    logit = -4.0 + 0.5 * x[:, 0] - 0.3 * x[:, 1] * x[:, 2] + 0.2 * x[:, 2] ** 2
    coef = M.fit_risk(x, 1.0 / (1.0 + np.exp(-logit)))
    np.testing.assert_allclose(M.predicted_risk(coef, x), logit, atol=1e-9)
    bound = math.log((1 - M.RISK_FLOOR) / M.RISK_FLOOR)
    assert np.all(np.abs(M.predicted_risk(coef, 100 * x)) <= bound)
    assert np.all(M.predicted_risk(None, x) == 0.0)


NOISE = 1.3  # the mesh's sampling spread at 2000 samples (docs/mesh.md)


@pytest.mark.slow
@pytest.mark.parametrize("sigma, runs", [(0.05, 400), (0.04, 200)])
def test_the_mesh_agrees_with_monte_carlo(sigma, runs):
    """The two estimate the same number, the expected front steps from the start on the step
    terrain. The mesh's (2000 samples) must lie within Monte Carlo's exact 95 % interval (runs
    seeds 0 .. runs - 1, every run failing within the 1000-step cap) widened by the mesh's own
    sampling noise: over sampling seeds 0, 1, 2 its estimate at sigma = 0.05 spreads 18.6 ..
    23.7 steps, so a factor NOISE on each side. The nearest-point mesh without its metric and risk
    coordinate gave 31.2 here (1.7 times Monte Carlo's), which this test refuses. The mesh's
    steps at rtol = atol = 1e-6 end within ~1e-5 of the exact state, far below the mesh's
    spacing; another CPU's rounding can only change which states the chaotic sampling walkers
    visit, i.e. draw another sample of that noise."""
    config = make_config(terrain="steps", terrain_sigma=sigma)
    with warnings.catch_warnings():  # every run fails, so S / F is the runs' mean steps to
        # failure whatever the law; at 0.05 their chance per step rises after the first steps
        # (less spread than memoryless failures), so the Poisson interval is if anything wide
        warnings.simplefilter("ignore", MemoryWarning)
        mc = mfpt(config, runs=runs, max_steps=1000, workers=2)
    assert mc.estimate.failures == runs
    low, high = mc.estimate.ci95
    with warnings.catch_warnings():  # the 100-point check mesh (coarse=20, to save time) is
        warnings.simplefilter("ignore", M.MeshWarning)  # too small to agree: not tested here
        mesh = M.mesh_mfpt(config, samples=2000, coarse=20, workers=2).mesh
    assert low / NOISE <= mesh["mfpt_steps"] <= high * NOISE, (mesh["mfpt_steps"], low, high)


def test_an_infinite_or_unconverged_mesh_mfpt_is_told_for_what_it_is():
    """A mesh without a path to failure from the start gives an infinite MFPT, which says that
    its points miss the states the walker fails from, not that the walker never fails (Monte
    Carlo fails at every sigma > 0 given time): each infinite one gets a warning line naming
    its mesh, a finite one none, Monte Carlo's output none. Two finite resolutions more than
    MESH_SPREAD apart (e.g. 601 and 1357 steps, the default mesh at sigma 0.03) get one line
    saying the mesh has not converged; MESH_SPREAD (1.5) times apart or closer, none."""
    from spinewalk.analysis.mesh import MESH_SPREAD, mesh_warnings

    out = {"method": "mesh", "mfpt_steps": 2098.0, "mesh_points": 2000,
           "mfpt_steps_coarse": math.inf, "mesh_points_coarse": 500}
    (line,) = mesh_warnings(out)
    assert "500-point mesh" in line and "mfpt_steps_coarse" in line and "--samples" in line
    assert len(mesh_warnings({**out, "mfpt_steps": math.inf})) == 2
    assert mesh_warnings({**out, "mfpt_steps_coarse": 2098.0 * MESH_SPREAD}) == []
    assert mesh_warnings({**out, "mfpt_steps_coarse": 2098.0 / MESH_SPREAD}) == []
    (line,) = mesh_warnings({**out, "mfpt_steps": 601.0, "mfpt_steps_coarse": 1357.0})
    assert "601 and 1357 steps, 2.26 times apart" in line and "not converged" in line
    assert mesh_warnings({**out, "mfpt_steps": 0.0, "mfpt_steps_coarse": 0.0}) == []
    assert len(mesh_warnings({**out, "mfpt_steps": 0.0, "mfpt_steps_coarse": 3.0})) == 1
    assert mesh_warnings({"method": "mc", "mfpt_steps": None}) == []


def test_the_python_api_warns_what_the_command_prints(monkeypatch):
    """``spinewalk.mfpt(method="mesh")`` in Python warns (MeshWarning) with the same lines the
    command prints, here for a chain whose fine mesh holds no path to failure (the chain built
    and solved stand-ins: the warning depends on the numbers only)."""

    def solved(chain):
        return {"lambda2": 1.0, "mfpt_stationary": math.inf,
                "mfpt_steps": math.inf if chain.points == 400 else 30.0}

    monkeypatch.setattr(M, "build_chain", lambda mesh, ex, n, seed, report: M.Chain(points=n))
    monkeypatch.setattr(M, "solve", solved)
    config = make_config(terrain="steps", terrain_sigma=0.02)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = M.mesh_mfpt(config, samples=400, workers=1)
    lines = M.mesh_warnings(result.to_dict())
    assert len(lines) == 1 and "400-point mesh holds no path to failure" in lines[0]
    assert [str(w.message) for w in caught if w.category is M.MeshWarning] == [
        lines[0].removeprefix("warning: ")]


def test_each_method_refuses_the_others_options():
    """An option the chosen method would ignore is refused before any work (exit 2, one line
    naming it): the mesh has no runs, cap, store, cluster or histogram; Monte Carlo no mesh.
    The Python API refuses the mesh a store or a cluster the same way."""
    from typer.testing import CliRunner

    from spinewalk.cli import app

    mesh = ["mfpt", "--method", "mesh", "--set", "terrain=steps", "--set", "terrain_sigma=0.05"]
    for extra, named in ((["--runs", "5"], "--runs"), (["--max-steps", "9"], "--max-steps"),
                         (["--store", "x.zarr"], "--store"), (["--plot", "x.png"], "--plot"),
                         (["--dask-local", "2"], "--dask-local")):
        res = CliRunner().invoke(app, [*mesh, *extra])
        assert res.exit_code == 2 and f"{named}: Monte Carlo's" in res.output, res.output
    for extra in (["--samples", "800"], ["--levels", "9"]):
        res = CliRunner().invoke(app, ["mfpt", "--runs", "2", *extra])
        assert res.exit_code == 2 and f"{extra[0]}: the mesh method's" in res.output, res.output
    with pytest.raises(ParameterError, match="store: Monte Carlo's"):
        mfpt(make_config(terrain="steps", terrain_sigma=0.05), method="mesh", store="x.zarr")


def test_the_mesh_command_warns_where_its_json_says_null():
    """`spinewalk mfpt --method mesh --json` end to end on a smooth step terrain (sigma = 0.012,
    where Monte Carlo's MFPT is above 1e4 steps and a 400-point mesh is expected to hold no path
    to failure): stdout is one JSON object, and stderr warns exactly for the MFPTs that are null
    there (which ones are null depends on which states the chaotic sampling visits, so the test
    checks the agreement, not the count)."""
    import json

    from typer.testing import CliRunner

    from spinewalk.cli import app

    res = CliRunner().invoke(app, ["mfpt", "--method", "mesh", "--set", "terrain=steps", "--set",
                                   "terrain_sigma=0.012", "--samples", "400", "--workers", "2",
                                   "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    nulls = [k for k in ("mfpt_steps", "mfpt_steps_coarse") if out[k] is None]
    assert res.stderr.count("holds no path to failure") == len(nulls)
    for key in nulls:
        assert f"({key} is infinite)" in res.stderr
    # The points hold the phases near the start's only: the phase wanders 0.0009 m per
    # square-root step at this sigma (docs/mesh.md), some 0.006 m over a sampling walker's 50
    # steps, so nearly all of the 0.383 m circle is empty, far more than PHASE_EMPTY of it.
    assert out["phase_empty_m"] > 0.5 * out["leg_spacing_m"]
    assert "of leg phase empty" in res.stderr
    # The table says "infinite" for each null, never a number.
    from spinewalk.cli.mfpt import _summary

    rows = dict(_summary(out))
    for key, label in (("mfpt_steps", "MFPT from the start"), ("mfpt_steps_coarse",
                                                               "coarser mesh")):
        assert rows[label].startswith("infinite") == (out[key] is None), (key, rows[label])
    assert f"moves it {1000 * out['phase_step_m']:.3g} mm" in rows["leg phase"]


def test_the_leg_phase_is_the_gap_modulo_the_leg_spacing():
    """The phase is the gap less the start's, wrapped into [-spacing / 2, spacing / 2): a whole
    leg spacing more or less is the same phase; the default walker's spacing is 2 R sin(pi / 8)
    = 0.3827 m."""
    spacing = M.leg_spacing(make_config())
    assert spacing == pytest.approx(2 * 0.5 * math.sin(math.pi / 8), rel=1e-15)
    gaps = 2.3 + np.array([0.0, 0.01, -0.01, spacing, -2 * spacing + 0.02, 0.5 * spacing - 1e-9])
    phase = M.leg_phase(gaps, 2.3, spacing)
    assert phase == pytest.approx([0.0, 0.01, -0.01, 0.0, 0.02, 0.5 * spacing - 1e-9], abs=1e-12)
    assert np.all((-spacing / 2 <= phase) & (phase < spacing / 2))


def test_the_largest_empty_arc_goes_round_the_circle():
    """On a circle of length 1: points at 0.1, 0.2, 0.9 leave 0.7 empty between 0.2 and 0.9;
    points at 0.45 and 0.55 leave 0.9 (round the back, through 0); one point the whole circle
    less nothing (1.0), none the whole circle."""
    assert M.largest_empty_arc(np.array([0.1, 0.2, 0.9]), 1.0) == pytest.approx(0.7)
    assert M.largest_empty_arc(np.array([-0.05, 0.05]), 1.0) == pytest.approx(0.9)
    assert M.largest_empty_arc(np.array([0.3]), 1.0) == pytest.approx(1.0)
    assert M.largest_empty_arc(np.array([]), 1.0) == 1.0


def test_a_mesh_whose_points_leave_the_phase_empty_is_warned():
    """mesh_warnings adds the leg-phase line only where the empty arc exceeds PHASE_EMPTY of the
    spacing (the two resolutions' MFPTs here agree, so no other line)."""
    out = {"method": "mesh", "mfpt_steps": 100.0, "mfpt_steps_coarse": 110.0,
           "mesh_points": 2000, "mesh_points_coarse": 500, "leg_spacing_m": 0.38}
    assert M.mesh_warnings({**out, "phase_empty_m": 0.9 * M.PHASE_EMPTY * 0.38}) == []
    (line,) = M.mesh_warnings({**out, "phase_empty_m": 0.3})
    assert "leave 0.3 m of the 0.38 m of leg phase empty" in line


def _ring(n: int, moves: dict[int, float], eps: float = 0.0):
    """A chain on n points equally spaced round a circle: from each point to the one ``k``
    further on with probability (1 - eps) moves[k]."""
    rows, cols, p = [], [], []
    for k, q in moves.items():
        rows.append(np.arange(n))
        cols.append((np.arange(n) + k) % n)
        p.append(np.full(n, (1 - eps) * q))
    return csr_matrix((np.concatenate(p), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n))


def test_the_chains_phase_wander_is_a_ring_random_walks_step():
    """On 20 points round a circle of length 1 (spacing h = 0.05), a walk of +-h with
    probability 1/2 each changes by a sum of independent +-h: over 200 steps its mean square is
    200 h^2 exactly, so the wander is h, although it goes round the circle (rms 14 h against
    the circle's 20 h): each move is taken on the circle, never as the difference of the end
    points. Staying put with probability 1/2 halves the mean square (h / sqrt 2); leaking
    the same eps from every point changes no surviving path's law; a chain that always fails
    has no wander (None)."""
    n, h = 20, 0.05
    phases = M.leg_phase(np.arange(n) * h, 0.0, 1.0)
    assert M.phase_wander(_ring(n, {1: 0.5, -1: 0.5}), phases, 1.0) == pytest.approx(h, rel=1e-12)
    lazy = _ring(n, {1: 0.25, -1: 0.25, 0: 0.5}, eps=0.01)
    assert M.phase_wander(lazy, phases, 1.0) == pytest.approx(h / math.sqrt(2), rel=1e-12)
    assert M.phase_wander(_ring(n, {1: 0.5}, eps=1.0), phases, 1.0) is None


def test_the_meshs_phase_step_is_the_walkers_on_the_real_terrain():
    """phase_step_m, the leg phase's rms change over the mesh's transitions (quantized draws,
    from its sampled states), is the walker's own: 100 walkers on the unquantized step terrain
    from the start (their first 40 front steps, those before a failure) at sigma 0.03 give
    0.0052 m (0.00535 from 200 walkers: 3 % between the two). Both sample walkers' first steps;
    the quantized draws keep the normal's variance and their fourth moment is 3.08 against 3
    (2.5 % on a mean square that is second order in the draws), and the 400-point mesh's value
    spreads 2 % over sampling seeds 0, 1, 2 (0.00530 .. 0.00539): 10 % is more than twice the
    three together in quadrature. The chain's own moves are reported beside it (phase_snap_m,
    phase_wander_m; docs/mesh.md measures them)."""
    sigma, walkers = 0.03, 100
    config = make_config(terrain="steps", terrain_sigma=sigma)
    rng = np.random.default_rng(7)
    y0, d0 = M.start_state(config)
    ys, ds = np.repeat(y0[None], walkers, axis=0), np.repeat(d0[None], walkers, axis=0)
    ds[:, K.D_NEXT[K.REAR]] = sigma * rng.standard_normal(walkers)
    gap = M.markov_coordinates(ys, ds, config.walker.phi)[:, M.GAP]
    alive, moves = np.ones(walkers, dtype=bool), []
    for _ in range(40):
        outcome, cause, _, ys, ds, _ = M.front_steps(config, ys, ds,
                                                     sigma * rng.standard_normal(walkers),
                                                     sigma * rng.standard_normal((walkers, 2)))
        alive &= (outcome == K.WALKING) & (cause == K.EndCause.FRONT_STEPS.value)
        after = M.markov_coordinates(ys, ds, config.walker.phi)[:, M.GAP]
        moves.append(M.leg_phase(after - gap, 0.0, M.leg_spacing(config))[alive])
        gap = after
    walker = float(np.sqrt(np.mean(np.concatenate(moves) ** 2)))
    with warnings.catch_warnings():  # a 400-point mesh at 0.03 is not converged: its MFPT
        warnings.simplefilter("ignore", M.MeshWarning)  # is not what this test checks
        out = M.mesh_mfpt(config, samples=400, workers=2).mesh
    assert out["phase_step_m"] == pytest.approx(walker, rel=0.10), (out["phase_step_m"], walker)
    assert out["phase_snap_m"] > 0 and out["phase_wander_m"] > 0
