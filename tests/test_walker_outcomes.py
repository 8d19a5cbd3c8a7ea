"""The run loop's rarer endings (diverged by runaway, by integrator failure, by a full event buffer),
chattering tension-only cables, and the ground reactions against Newton's laws."""

import math

import numpy as np
import pytest

import spinewalk as sw
from spinewalk import Outcome
from spinewalk import _kernel as K
from spinewalk._kernel import witness
from spinewalk.model.dynamics import ground_reactions
from spinewalk.model.packing import pack
from spinewalk.simulate import RawRun, Trajectory, kernel_options


def kernel(config, start=None, *, max_events=1000, max_steps=10**6, chatter_s=K.CHATTER_S):
    """simulate_kernel called directly, with the event and step budgets the caller picks (simulate()
    sizes them from t_end) and the chatter interval ``chatter_s`` (the kernel's Options)."""
    start = start or sw.rest_state(config)
    p = pack(config, start)
    y0, _ = start.reduced()
    r = config.run
    options = kernel_options(r, max_steps)._replace(chatter_s=float(chatter_s))
    out = K.simulate_kernel(p, y0, 0.0, r.t_end, options, np.empty(0), r.stop_on_lift_off,
                            max_events, 0)
    return out._asdict()


# ---- diverged -----------------------------------------------------------------------------------


@pytest.mark.numerics
def test_runaway_ends_the_run_when_a_rate_first_reaches_rate_max():
    """The runaway guard is rate_max - max|rate|: with rate_max = 2.5 rad/s (the start spins at
    2 rad/s and speeds up downhill) the run diverges at the first instant a rate reaches 2.5, located
    like any guard: the fastest rate at t_final is 2.5 to 1e-9, and every sample before is slower."""
    traj = sw.simulate(rate_max=2.5, output_rate=1000)
    assert traj.outcome is Outcome.DIVERGED
    assert traj.cause.message == "an angular rate exceeded rate_max"
    assert 0 < traj.t_final < 1
    assert np.max(np.abs(traj.final_state.qdot)) == pytest.approx(2.5, abs=1e-9)
    ts = traj.timeseries
    assert ts["time"].values[-1] <= traj.t_final
    rates = np.concatenate([np.abs(ts[v].values).ravel() for v in ("dtheta", "dgamma")])
    assert rates.max() < 2.5


def test_a_start_faster_than_rate_max_diverges_at_once():
    """A start already past a terminal guard ends at t = 0: the default start spins at 2 rad/s."""
    traj = sw.simulate(rate_max=1.5, output_rate=0)
    assert traj.outcome is Outcome.DIVERGED and traj.t_final == 0.0
    assert traj.n_steps(0) == traj.n_steps(1) == 0


@pytest.mark.numerics
def test_step_budget_exhausted_is_an_integrator_failure():
    """The kernel turns an integrator that stops short of t_end (here TOO_MANY_STEPS after 10
    steps) into outcome diverged with cause SOLVER (-2), at the time it reached."""
    cfg = sw.make_config(t_end=2.0)
    out = kernel(cfg, max_steps=10)
    assert out["outcome"] == K.DIVERGED and out["cause"] == K.EndCause.SOLVER
    assert out["n_steps"] == 10
    assert 0 < out["t_final"] < cfg.run.max_step * 10 + 1e-12  # at most 10 steps of max_step
    assert np.all(np.isfinite(out["y_final"]))


@pytest.mark.numerics
@pytest.mark.slow
def test_integrator_failure_through_simulate():
    """Through simulate(): max_step = 2e-8 s needs 2.5e6 steps for 0.05 s, over simulate()'s
    budget of 2e6 + 1e5 t_end steps, so the run ends diverged, 'integrator failure', at the time
    the budget ran out (about 2.005e6 steps of 2e-8 s = 0.0401 s)."""
    traj = sw.simulate(max_step=2e-8, t_end=0.05, output_rate=0)
    assert traj.outcome is Outcome.DIVERGED
    assert traj.cause.message.startswith("integrator failure")
    assert traj.raw.n_steps == 2_000_000 + int(100_000 * 0.05)
    assert traj.t_final == pytest.approx(traj.raw.n_steps * 2e-8, rel=1e-6)


@pytest.mark.numerics
@pytest.mark.parametrize("max_events", [0, 1, 3])
def test_full_event_buffer_ends_the_run_at_the_next_touchdown(max_events):
    """With room for n touchdown records the run stops (diverged, cause EVENTS_FULL, -3) at
    touchdown n + 1, whose time is that of the same touchdown in an unbounded run; the n records
    kept are the unbounded run's first n."""
    cfg = sw.make_config(t_end=2.0)
    free = sw.simulate(cfg, output_rate=0)
    times = free.events["time"].values
    out = kernel(cfg, max_events=max_events)
    assert out["outcome"] == K.DIVERGED and out["cause"] == K.EndCause.EVENTS_FULL
    assert out["n_events"] == max_events
    assert out["t_final"] == pytest.approx(times[max_events], abs=1e-12)
    np.testing.assert_array_equal(out["events"][:max_events, K.EV_T], times[:max_events])
    raw = RawRun(int(out["outcome"]), int(out["cause"]), float(out["t_final"]), out["y_final"],
                 out["data_final"], out["events"][:max_events], np.empty(0), np.empty((0, K.NY)),
                 np.empty((0, 4)), np.empty(0), out["g_min"], float(out["lift_off_t"]),
                 int(out["lift_off_wheel"]), int(out["n_steps"]), int(out["n_rhs"]))
    traj = Trajectory(cfg, sw.rest_state(cfg), raw)
    assert traj.outcome is Outcome.DIVERGED and traj.cause.message.startswith("event buffer full")
    assert traj.summary()["speed_mps"] is None  # no measures of a run that did not walk


# ---- chattering tension-only cables ---------------------------------------------------------------

# A tension-only spine whose cable guards used to re-fire at the instant they fired (found by
# running a copy of the kernel without the chatter rule on random round spines: it then made no
# progress from t = 0.265 s on, until its step budget was spent). The re-fire came from the
# integrator's event state lying ~1e-16 on the uncrossed side of the guard, since fixed
# (test_integrator.py::test_restarting_at_an_event_goes_on_to_the_next_crossing).
CHATTERING = {"alpha": 120.0, "kappa": 0.4, "k": 2900.0, "c": 13.0, "cable": "tension_only",
              "t_end": 2.0}


@pytest.mark.numerics
def test_chattering_cables_end_in_a_defined_outcome_with_the_energy_balance():
    """With the chatter rule the run reaches t_end walking in a bounded number of steps, and the
    energy balance E(t) - E(0) + losses closes to the 1e-7 documented for tension-only cables
    (docs/model.md; measured 5.5e-9 here), the cables never pushing."""
    traj = sw.simulate(**CHATTERING, output_rate=500)
    assert traj.outcome is Outcome.WALKING and traj.t_final == 2.0
    assert traj.raw.n_steps < 20_000  # measured 1256; the unprotected loop spends any budget
    assert abs(traj.summary()["energy_residual_rel"]) < 1e-7
    assert traj.timeseries["tension"].values.min() >= 0.0


@pytest.mark.numerics
@pytest.mark.slow
def test_without_the_chatter_rule_the_same_run_still_walks():
    """The case above used to chatter only because the integrator returned its event state ~1e-16
    on the uncrossed side of a cable guard, which then fired again at once (fixed: the state is
    evaluated at the very fraction where the root was bracketed). Run with chatter_s = 0 (no
    guard ever switched off) the same run now walks to t_end like the protected one, to the same
    final state: no guard re-fires at the instant it fired."""
    cfg = sw.make_config(**CHATTERING, output_rate=0)
    budget = 100_000
    protected = kernel(cfg, max_steps=budget)
    assert protected["outcome"] == K.WALKING and protected["t_final"] == 2.0
    free = kernel(cfg, max_steps=budget, chatter_s=0.0)
    assert free["outcome"] == K.WALKING and free["t_final"] == 2.0
    assert free["n_steps"] < budget // 10
    np.testing.assert_allclose(free["y_final"], protected["y_final"], atol=1e-9)


# ---- the guard table ------------------------------------------------------------------------------

GUARD_CASES = {
    "linear": {},
    "tension_only": {"cable": "tension_only", "alpha": 120, "kappa": 0.5},  # locked regimes
    "driven": {"controller": "phase", "t_ramp": 0.3, "A_bottom": 0.005, "A_top": 0.003,
               "T_rear": 0.5, "psi_T_rear": 1.0},  # strokes, hinge torques, work quadratures
}


@pytest.mark.parametrize("case", list(GUARD_CASES))
def test_guards_are_the_guard_tables_functions(case):
    """At a state inside a run, guards() writes each group of layout.GUARD_TABLE at the indices
    the table gives it (G_*, GUARD_NAMES), with the values of the function the table names; and
    the root search's guard(k), which computes only what its group's ``locate`` says, returns
    the very number guards() writes to g[k], for every guard."""
    traj = sw.simulate(**GUARD_CASES[case], t_end=0.7, output_rate=0)
    assert traj.outcome is Outcome.WALKING
    p = K.Packed(pack(traj.config).model, traj.raw.data_final.copy())
    t, y = traj.t_final, traj.raw.y_final
    g = np.full(K.N_GUARDS, np.nan)
    K.guards(t, y, p, g)
    inputs = witness.guard_inputs(t, y, p, K.LOCATE_MECHANICS)
    first = 0
    for row, function in zip(K.GUARD_TABLE, witness.GUARD_FUNCTIONS, strict=True):
        assert function.__name__ == row.function
        n = len(row.members)
        np.testing.assert_array_equal(g[first:first + n], function(t, y, p, inputs), err_msg=row.name)
        assert all(name.startswith(row.name) for name in K.GUARD_NAMES[first:first + n])
        first += n
    assert first == K.N_GUARDS and np.all(np.isfinite(g) | np.isposinf(g))
    alone = [witness.guard(k, t, y, p, np.empty(K.N_GUARDS)) for k in range(K.N_GUARDS)]
    np.testing.assert_array_equal(alone, g)


def test_guard_indices_and_directions_are_the_stored_ones():
    """Stored results hold guard indices as causes, so the table keeps the order and directions
    the results were computed with (regression pin): the named indices, the directions (+1 rising
    for forward touchdowns, 0 either way for the switches, -1 falling else), 35 guards: the
    terrain's end, the newest, comes last, so the 34 before it keep their indices."""
    assert (K.G_TOUCH_R, K.G_BACK_R, K.G_FALL_R, K.G_COLLAPSE, K.G_LIFT_R, K.G_RUNAWAY,
            K.G_STALL_R, K.G_SLACK, K.G_CLIP, K.G_STROKE_TURN, K.G_HINGE_TORQUE, K.G_HINGE_TURN,
            K.G_SLOW_R, K.G_RAMP, K.G_TERRAIN_END, K.N_GUARDS) == (
        0, 2, 4, 6, 10, 12, 13, 15, 19, 23, 27, 29, 31, 33, 34, 35)
    assert K.GUARD_DIRECTION.tolist() == [1] * 2 + [-1] * 13 + [0] * 16 + [-1] * 4
    assert K.GUARD_DIRECTION.dtype == np.int64
    assert len(set(K.GUARD_NAMES)) == K.N_GUARDS


# ---- ground reactions ---------------------------------------------------------------------------


@pytest.mark.numerics
@pytest.mark.parametrize("phi", [0.0, 0.1, -0.2])
def test_ground_reaction_of_a_standing_walker_is_its_weight(phi):
    """Legs and rods vertical (theta = gamma = 0) at rest, with no cables (k = c = 0), is a static
    equilibrium on any slope: each foot carries the half's weight (m + m_l) g, which is
    (m + m_l) g cos(phi) along the slope normal and -(m + m_l) g sin(phi) downhill (friction holds
    the foot against the slope)."""
    cfg = sw.make_config(phi=phi, k=0, c=0)
    w = cfg.walker
    front = 2.0  # the front foot 2 m downhill of the rear one
    q = np.array([0.0, 0.0, 0.0, 0.0, front * math.cos(phi), -front * math.sin(phi), 0.0, 0.0])
    state = sw.State(q, np.zeros(8))
    np.testing.assert_allclose(sw.dynamics.accelerations(state, cfg), 0.0, atol=1e-15)
    weight = (w.m + w.m_l) * w.g
    expected = [weight * math.cos(phi), -weight * math.sin(phi)]
    np.testing.assert_allclose(ground_reactions(state, cfg), [expected, expected], rtol=1e-14,
                               atol=1e-13)


def momentum(ts, cfg, wheel):
    """Linear momentum (px, pz) of one half, from its angles and rates: hub m + m_l at
    foot + R (sin theta, cos theta), the rod's centre l_c further along (sin gamma, cos gamma)."""
    w = cfg.walker
    th = ts["theta"].values[:, wheel]
    ga = ts["gamma"].values[:, wheel]
    om = ts["dtheta"].values[:, wheel]
    nu = ts["dgamma"].values[:, wheel]
    px = (w.m + w.m_l) * w.R * om * np.cos(th) + w.m_l * w.lc * nu * np.cos(ga)
    pz = -(w.m + w.m_l) * w.R * om * np.sin(th) - w.m_l * w.lc * nu * np.sin(ga)
    return np.stack([px, pz], axis=1)


def ground_force_xz(ts, cfg, wheel):
    """The reported (normal, tangential) ground force of one foot, back in (x, z)."""
    phi = cfg.walker.phi
    n = ts["normal_force"].values[:, wheel]
    t = ts["tangential_force"].values[:, wheel]
    return np.stack([n * math.sin(phi) + t * math.cos(phi), n * math.cos(phi) - t * math.sin(phi)],
                    axis=1)


RATE = 10_000  # Hz
# The five-point derivative's truncation error (dt^4/30 |p^(5)|) is negligible at 10 kHz; what is
# left is the trajectory's own error (rtol = 1e-10 on p ~ 1 N s) divided by dt: ~1e-6 N (measured
# 5.9e-7 N with the cables, 2e-9 N without). 5e-6 N is 3e-7 of the feet's ~16 N.
NEWTON_TOL = 5e-6


def rate_of(p):
    """d/dt of samples at RATE, by the five-point central difference (drops 2 samples each end)."""
    return (-p[4:] + 8 * p[3:-1] - 8 * p[1:-3] + p[:-4]) * (RATE / 12)


@pytest.fixture(scope="module")
def first_stance():
    """The default start up to just before its first touchdown (0.2098 s): one smooth stance."""
    return sw.simulate(t_end=0.2, output_rate=RATE)


@pytest.mark.numerics
def test_ground_forces_on_both_feet_are_newtons_second_law(first_stance):
    """Newton's second law for the whole walker: the cable forces are internal, so the two ground
    forces add up to the rate of the total momentum plus the weight 2 (m + m_l) g. The momentum
    comes from the trajectory's angles and rates and its rate from five-point differences, so this
    checks the reported forces against the integrated motion, not against the formula that made
    them."""
    ts, cfg = first_stance.timeseries, first_stance.config
    w = cfg.walker
    total = momentum(ts, cfg, 0) + momentum(ts, cfg, 1)
    force = (ground_force_xz(ts, cfg, 0) + ground_force_xz(ts, cfg, 1))[2:-2]
    expected = rate_of(total) + np.array([0.0, 2 * (w.m + w.m_l) * w.g])
    assert np.abs(force[:, 1]).max() > 10  # the feet really carry the walker (~16 N)
    np.testing.assert_allclose(force, expected, rtol=0, atol=NEWTON_TOL)
    # The cables really act on each half: one half alone misses its cable force by up to ~2 N.
    alone = rate_of(momentum(ts, cfg, 0)) + np.array([0.0, (w.m + w.m_l) * w.g])
    assert np.abs(ground_force_xz(ts, cfg, 0)[2:-2] - alone).max() > 1000 * NEWTON_TOL


@pytest.mark.numerics
def test_without_cables_each_foot_carries_its_own_half():
    """With k = c = 0 the halves are independent: each foot's ground force alone is its half's
    rate of momentum plus its weight (m + m_l) g (five-point differences of the trajectory)."""
    traj = sw.simulate(k=0, c=0, t_end=0.2, output_rate=RATE)
    ts, cfg = traj.timeseries, traj.config
    w = cfg.walker
    assert traj.n_steps(0) == traj.n_steps(1) == 0
    for wheel in (0, 1):
        expected = rate_of(momentum(ts, cfg, wheel)) + np.array([0.0, (w.m + w.m_l) * w.g])
        np.testing.assert_allclose(ground_force_xz(ts, cfg, wheel)[2:-2], expected, rtol=0,
                                   atol=NEWTON_TOL)
