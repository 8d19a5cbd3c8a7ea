"""The generic hybrid integrator (DOP853 + dense output + guard location) on problems with known
answers, in the manner of scipy's tests of ``solve_ivp`` (scipy/integrate/_ivp/tests/test_ivp.py):
error against the exact solution within a bound that scales with the tolerances, convergence as the
tolerances tighten, dense output at requested times, event times, directions, simultaneity and the
failure codes. The walker is not involved: the rhs and guards here are the tests' own.

One model function covers every problem, so that numba compiles the integrator only once:
``y' = A y + b + (q y0^2, 0)`` for a 2-state y, with ``A = p[0:4]`` (row major), ``b = p[4:6]``,
``q = p[10]``; ``p[11] = 1`` raises the integrator's alarm after every step (the walker raises it
when a locked cable law fails at a stage), so that each step is scanned. Exponential decay, the
harmonic oscillator and a falling ball are affine (q = 0);
``y0' = y0^2`` (A = 0, q = 1) blows up at ``t = 1/y0(0)``. There is one guard function,
``g = [y0 - p[6], y1 - p[7], t - p[8], t - p[9]]``: level crossings of each state and two clock
guards whose roots are known exactly.
"""

import math

import numpy as np
import pytest
from numba import njit

from spinewalk._kernel import integrator as H
from spinewalk._kernel.integrator import integrate_to_event

N_P = 12
N_G = 4


@njit
def model_rhs(t, y, p, out):
    out[0] = p[0] * y[0] + p[1] * y[1] + p[4] + p[10] * y[0] * y[0]
    out[1] = p[2] * y[0] + p[3] * y[1] + p[5]


@njit
def alarm(p):
    return p[11] != 0.0


@njit
def level_guards(t, y, p, g):
    g[0] = y[0] - p[6]
    g[1] = y[1] - p[7]
    g[2] = t - p[8]
    g[3] = t - p[9]


@njit
def level_guard(k, t, y, p):
    g = np.empty(N_G)
    level_guards(t, y, p, g)
    return g[k]


def make_runner(rhs):
    """A compiled loop that calls integrate_to_event until t_end, recording every event (the
    caller's side of the contract: restart from the event state with the suggested step)."""

    @njit
    def run(direction, active, t0, y0, t_end, p, rtol, atol, h_max, t_tol, simultaneous_s,
            out_times, max_steps, max_events):
        y = y0.copy()
        n = y.shape[0]
        out_y = np.full((out_times.shape[0], n), np.nan)
        g_min = np.full(N_G, np.inf)
        fired = np.zeros(N_G, dtype=np.bool_)
        ev_t = np.empty(max_events)
        ev_y = np.empty((max_events, n))
        ev_fired = np.zeros((max_events, N_G), dtype=np.bool_)
        t = t0
        h = 0.0
        out_k = 0
        n_ev = 0
        steps = 0
        while True:
            code, t, h, out_k, ns, nr = integrate_to_event(
                rhs, level_guards, level_guard, alarm, direction, active, t, y, t_end, h, p, rtol,
                atol, h_max, t_tol, simultaneous_s, out_times, out_y, out_k, g_min, fired, max_steps - steps)
            steps += ns
            if code != H.EVENT:
                break
            ev_t[n_ev] = t
            ev_y[n_ev] = y
            ev_fired[n_ev] = fired
            n_ev += 1
            if n_ev == max_events:
                break
        return code, t, y, out_y, out_k, ev_t[:n_ev], ev_y[:n_ev], ev_fired[:n_ev], steps, g_min

    return run


run_model = make_runner(model_rhs)


def params(A=((0.0, 0.0), (0.0, 0.0)), b=(0.0, 0.0), levels=(0.0, 0.0), clocks=(1e9, 1e9),
           square=0.0, alarmed=False):
    p = np.zeros(N_P)
    p[10] = square
    p[11] = float(alarmed)
    p[0:4] = np.ravel(A)
    p[4:6] = b
    p[6:8] = levels
    p[8:10] = clocks
    return p


def integrate(p, y0, t_end, *, t0=0.0, direction=(0, 0, 1, 1), active=(False,) * 4,
              rtol=1e-10, atol=1e-10, h_max=np.inf, t_tol=1e-12, simultaneous_s=1e-10,
              out_times=(), max_steps=100_000, max_events=100):
    code, t, y, out_y, out_k, ev_t, ev_y, ev_fired, steps, g_min = run_model(
        np.array(direction, dtype=np.int64), np.array(active, dtype=np.bool_), float(t0),
        np.array(y0, dtype=float), float(t_end), p, rtol, atol, h_max, t_tol, simultaneous_s,
        np.array(out_times, dtype=float), max_steps, max_events)
    return {"code": code, "t": t, "y": y, "out_y": out_y, "out_k": out_k, "ev_t": ev_t,
            "ev_y": ev_y, "ev_fired": ev_fired, "steps": steps, "g_min": g_min}


OMEGA = 2.0
OSCILLATOR = params(A=((0.0, 1.0), (-OMEGA ** 2, 0.0)))  # x'' = -w^2 x: x = cos(w t) from (1, 0)
DECAY = params(A=((-1.0, 0.0), (0.0, -3.0)))  # y_i = y_i(0) exp(-lambda_i t)


def oscillator_exact(t):
    t = np.asarray(t)
    return np.stack([np.cos(OMEGA * t), -OMEGA * np.sin(OMEGA * t)], axis=-1)


def decay_exact(t):
    t = np.asarray(t)
    return np.stack([np.exp(-t), 2.0 * np.exp(-3.0 * t)], axis=-1)


def scaled_error(y, exact, rtol, atol):
    """|error| in units of the local tolerance atol + rtol |y|, as scipy's tests measure it."""
    return np.abs(y - exact) / (atol + rtol * np.abs(exact))


# ---- accuracy of the end state and of the dense output ------------------------------------------


@pytest.mark.numerics
@pytest.mark.parametrize("rtol", [1e-6, 1e-9, 1e-12])
@pytest.mark.parametrize("problem", ["decay", "oscillator"])
def test_end_state_and_dense_output_match_the_exact_solution(problem, rtol):
    """Exact solutions: y = (e^-t, 2 e^-3t) and (cos 2t, -2 sin 2t). The global error at the end
    and at 40 dense-output times stays within a few local tolerances (scipy's test_integration
    asserts < 5 for its problems over a comparable span); the bound 20 covers the growth of the
    oscillator's phase error over 3 periods."""
    p, exact, y0 = ((DECAY, decay_exact, (1.0, 2.0)) if problem == "decay"
                    else (OSCILLATOR, oscillator_exact, (1.0, 0.0)))
    t_end = 3 * math.pi  # three periods of the oscillator
    times = np.linspace(0.0, t_end, 40)
    atol = rtol
    r = integrate(p, y0, t_end, rtol=rtol, atol=atol, out_times=times)
    assert r["code"] == H.REACHED_END
    assert r["t"] == t_end  # the last step is cut to land on t_end exactly
    assert r["out_k"] == len(times)  # every output time was filled, t_end included
    assert np.max(scaled_error(r["y"], exact(t_end), rtol, atol)) < 20
    assert np.max(scaled_error(r["out_y"], exact(times), rtol, atol)) < 20
    assert r["out_y"][0] == pytest.approx(y0, abs=1e-15)  # t = 0 is the initial state


@pytest.mark.numerics
def test_error_falls_with_the_tolerance():
    """Convergence: DOP853's error is controlled by the tolerance, so each 1000-fold tighter
    tolerance lowers the oscillator's global error by at least 100 (and the work grows)."""
    t_end = 3 * math.pi
    errors, steps = [], []
    for tol in (1e-5, 1e-8, 1e-11):
        r = integrate(OSCILLATOR, (1.0, 0.0), t_end, rtol=tol, atol=tol)
        errors.append(np.max(np.abs(r["y"] - oscillator_exact(t_end))))
        steps.append(r["steps"])
    assert errors[0] > 100 * errors[1] > 100 * 100 * errors[2]
    assert steps[0] < steps[1] < steps[2]
    assert errors[-1] < 1e-9


@pytest.mark.numerics
def test_nonlinear_problem_before_its_blow_up():
    """y' = y^2, y(0) = 1 has y = 1 / (1 - t); at t = 0.9 (y = 10) and at dense times the solver
    keeps within a few local tolerances of it, the relative error being what rtol controls."""
    times = np.linspace(0.0, 0.9, 10)
    rtol = atol = 1e-10
    r = integrate(params(square=1.0), (1.0, 0.0), 0.9, rtol=rtol, atol=atol, out_times=times)
    assert r["code"] == H.REACHED_END
    assert np.max(scaled_error(r["out_y"][:, 0], 1 / (1 - times), rtol, atol)) < 20
    assert np.max(scaled_error(r["y"][0], 10.0, rtol, atol)) < 20


def test_max_step_bounds_the_step():
    """h_max caps the step: reaching t_end = 1 with h_max = 0.01 takes at least 100 steps, where
    the unbounded solver needs only a handful on this smooth decay."""
    free = integrate(DECAY, (1.0, 2.0), 1.0)
    capped = integrate(DECAY, (1.0, 2.0), 1.0, h_max=0.01)
    assert free["steps"] < 30
    assert capped["steps"] >= 100


# ---- events -------------------------------------------------------------------------------------


@pytest.mark.numerics
def test_oscillator_zero_crossings_are_located_to_event_tol():
    """x = cos(2 t) crosses zero at t_k = pi/4 + k pi/2. Started at each extremum t = k pi/2 from
    the exact state, the integrator stops at the next crossing within event_tol plus the dense
    output's error (|dx/dt| = 2 there, so an error of 1e-12 in x is 5e-13 s), at or just past the
    root (the guard has crossed), with x = 0 and |dx/dt| = w there."""
    for k in range(7):
        t0 = k * np.pi / 2
        r = integrate(OSCILLATOR, oscillator_exact(t0), t0 + 1.0, t0=t0,
                      active=(True, False, False, False), rtol=1e-12, atol=1e-12, t_tol=1e-12,
                      max_events=1)
        exact = t0 + np.pi / 4
        assert r["code"] == H.EVENT and len(r["ev_t"]) == 1
        assert r["t"] == pytest.approx(exact, abs=2e-12)
        assert r["t"] >= exact - 1e-12
        assert abs(r["y"][0]) < 5e-12
        assert abs(r["y"][1]) == pytest.approx(OMEGA, rel=1e-10)
        assert r["ev_fired"][0].tolist() == [True, False, False, False]


@pytest.mark.numerics
def test_restarting_at_an_event_goes_on_to_the_next_crossing():
    """The caller may restart from the returned event state without a reset (the walker does this
    for its cable switches): the guard has already crossed there, so the run goes on and sees each
    zero crossing of x = cos(w t) once, for three frequencies over 20 s (about 60 crossings)."""
    for omega in (2.0, 3.0, 5.0):
        p = params(A=((0.0, 1.0), (-omega ** 2, 0.0)))
        r = integrate(p, (1.0, 0.0), 20.0, active=(True, False, False, False), rtol=1e-12,
                      atol=1e-12, max_events=200)
        exact = (np.pi / 2 + np.pi * np.arange(100)) / omega
        exact = exact[exact < 20.0]
        assert r["code"] == H.REACHED_END
        np.testing.assert_allclose(r["ev_t"], exact, atol=1e-11)


@pytest.mark.numerics
def test_a_coarse_event_tol_is_honoured():
    """The root is located to event_tol (the width of the last bracket), not better than asked:
    with t_tol = 1e-4 s each crossing time lies within 1e-4 s after the exact one."""
    r = integrate(OSCILLATOR, (1.0, 0.0), 4.0, active=(True, False, False, False),
                  rtol=1e-12, atol=1e-12, t_tol=1e-4)
    exact = np.pi / 4 + np.arange(3) * np.pi / 2
    assert len(r["ev_t"]) == 3
    assert np.all(r["ev_t"] - exact >= -1e-12)
    assert np.all(r["ev_t"] - exact <= 1e-4 + 1e-12)


@pytest.mark.numerics
def test_falling_ball_hits_the_ground_at_sqrt_2h_over_g():
    """z'' = -g from height h at rest reaches z = 0 at t = sqrt(2 h / g) with speed sqrt(2 g h)."""
    g, h = 9.81, 2.0
    ball = params(A=((0.0, 1.0), (0.0, 0.0)), b=(0.0, -g))
    r = integrate(ball, (h, 0.0), 5.0, direction=(-1, 0, 1, 1),
                  active=(True, False, False, False), max_events=1)
    assert r["code"] == H.EVENT
    assert r["t"] == pytest.approx(math.sqrt(2 * h / g), abs=2e-12)
    assert r["y"][1] == pytest.approx(-math.sqrt(2 * g * h), rel=1e-12)
    assert abs(r["y"][0]) < 1e-11


@pytest.mark.numerics
@pytest.mark.parametrize("direction, first", [(H.RISING, 3 * np.pi / 4), (H.FALLING, np.pi / 4),
                                              (H.EITHER, np.pi / 4)])
def test_direction_selects_which_crossings_fire(direction, first):
    """x = cos(2 t) falls through 0 first at pi/4 and rises through it first at 3 pi/4: a RISING
    guard stops at 3 pi/4 (it ignores the falling crossing), FALLING and EITHER at pi/4."""
    r = integrate(OSCILLATOR, (1.0, 0.0), 6.0, direction=(direction, 0, 1, 1),
                  active=(True, False, False, False), rtol=1e-12, atol=1e-12, max_events=1)
    assert r["code"] == H.EVENT
    assert r["t"] == pytest.approx(first, abs=2e-12)
    # dx/dt at a rising crossing is +w, at a falling one -w.
    assert r["y"][1] == pytest.approx(OMEGA if first > 1 else -OMEGA, rel=1e-9)


def test_inactive_guards_never_fire():
    """Only active guards stop the integration: with the level guard switched off the run goes
    straight to t_end, although x crosses zero many times."""
    r = integrate(OSCILLATOR, (1.0, 0.0), 6.0, active=(False, False, False, False))
    assert r["code"] == H.REACHED_END and len(r["ev_t"]) == 0


@pytest.mark.numerics
def test_guard_minimum_is_tracked():
    """g_min is the running minimum of each guard over the accepted step ends and the event state:
    for x = cos(2 t) over 3 periods it cannot go below -1 and, with steps of at most 0.05 s, comes
    within 1 - cos(0.1) = 5e-3 of it."""
    r = integrate(OSCILLATOR, (1.0, 0.0), 3 * math.pi, h_max=0.05)
    assert -1.0 - 1e-9 <= r["g_min"][0] <= -1.0 + 5e-3
    assert r["g_min"][1] == pytest.approx(-OMEGA, abs=2 * 5e-3)


@pytest.mark.numerics
@pytest.mark.parametrize("gap, together", [(0.0, True), (1e-12, True), (1e-9, False),
                                           (1e-6, False)])
def test_simultaneous_guards_fire_together_within_simultaneous_s(gap, together):
    """Two clock guards t - 0.5 and t - (0.5 + gap): roots exactly known. Within simultaneous_s
    = 1e-10 s of each other both fire in one event, at the later root 0.5 + gap (where both have
    crossed); further apart the first fires alone at 0.5 and the second in the next event, at
    0.5 + gap."""
    t1 = 0.5
    p = params(A=((-1.0, 0.0), (0.0, -1.0)), clocks=(t1, t1 + gap))
    r = integrate(p, (1.0, 1.0), 1.0, active=(False, False, True, True), t_tol=1e-13,
                  simultaneous_s=1e-10)
    assert r["code"] == H.REACHED_END
    assert r["ev_t"][0] == pytest.approx(t1 + gap if together else t1, abs=1e-13)
    if together:
        assert r["ev_fired"][0].tolist() == [False, False, True, True]
    else:
        assert len(r["ev_t"]) == 2
        assert r["ev_fired"][0].tolist() == [False, False, True, False]
        assert r["ev_fired"][1].tolist() == [False, False, False, True]
        assert r["ev_t"][1] == pytest.approx(t1 + gap, abs=1e-13)
    # The state is continuous through the events: still e^-t at the end.
    np.testing.assert_allclose(r["y"], math.exp(-1.0), rtol=1e-9)


@pytest.mark.numerics
def test_a_guard_that_fired_together_does_not_fire_again():
    """Clock guards t - 0.5 and t - (0.5 + 1e-12) fire together (gap < simultaneous_s); each
    crossing is one event, so the run to t_end has exactly one."""
    p = params(A=((-1.0, 0.0), (0.0, -1.0)), clocks=(0.5, 0.5 + 1e-12))
    r = integrate(p, (1.0, 1.0), 1.0, active=(False, False, True, True), t_tol=1e-13,
                  simultaneous_s=1e-10)
    assert r["ev_fired"][0].tolist() == [False, False, True, True]
    assert len(r["ev_t"]) == 1


@pytest.mark.numerics
def test_dense_output_continues_across_events():
    """Outputs requested before, at, between and after two events (clock guards at 1.05 s and
    at the output time 2.5 s) are all filled and match x = cos(2 t): restarting at an
    event loses no output time and fills none twice."""
    times = np.linspace(0.0, 6.0, 61)
    rtol = atol = 1e-11
    p = params(A=((0.0, 1.0), (-OMEGA ** 2, 0.0)), clocks=(1.05, times[25]))
    r = integrate(p, (1.0, 0.0), 6.0, active=(False, False, True, True), rtol=rtol, atol=atol,
                  out_times=times)
    np.testing.assert_allclose(r["ev_t"], [1.05, times[25]], atol=1e-12)
    assert r["out_k"] == len(times)
    assert np.max(scaled_error(r["out_y"], oscillator_exact(times), rtol, atol)) < 20


# ---- failure codes ------------------------------------------------------------------------------


@pytest.mark.numerics
def test_blow_up_in_finite_time_is_step_too_small():
    """y' = y^2 from y(0) = 1 is 1 / (1 - t), infinite at t = 1: the step shrinks with the distance
    to the singularity until it is below 10 ulps of t, and the integrator gives up there
    (STEP_TOO_SMALL) with y huge, instead of stepping over the singularity to t_end = 2. The
    numerical solution's own blow-up time differs from 1 by its accumulated error, so the stop is
    within 1e-8 of t = 1 (measured: 1 + 1.8e-11 at rtol = 1e-10)."""
    r = integrate(params(square=1.0), (1.0, 0.0), 2.0)
    assert r["code"] == H.STEP_TOO_SMALL
    assert abs(r["t"] - 1.0) < 1e-8
    assert 1e10 < r["y"][0] < np.inf


@pytest.mark.numerics
def test_max_steps_gives_too_many_steps():
    """With h_max = 0.01 the run to t = 1 needs 100 steps: a budget of 10 stops after exactly 10
    steps, at t = 0.1, with the state still the exact solution there."""
    r = integrate(DECAY, (1.0, 2.0), 1.0, h_max=0.01, max_steps=10)
    assert r["code"] == H.TOO_MANY_STEPS
    assert r["steps"] == 10
    assert r["t"] == pytest.approx(0.1, abs=1e-12)
    np.testing.assert_allclose(r["y"], decay_exact(r["t"]), rtol=1e-10)


@pytest.mark.numerics
def test_a_guard_starting_at_zero_does_not_fire_there():
    """A crossing needs a sign change from a nonzero value: started exactly on x = 0 (the state
    (0, -w) is cos(w t + pi/2) shifted to t = 0), the guard x fires first at the next root,
    pi / w later, not at t = 0 (simulate_kernel relies on this: a new stance leg that starts on
    its backward-touchdown line is judged by hand, its guard cannot see that crossing)."""
    r = integrate(OSCILLATOR, (0.0, -OMEGA), 3.0, active=(True, False, False, False),
                  rtol=1e-12, atol=1e-12, max_events=1)
    assert r["code"] == H.EVENT
    assert r["t"] == pytest.approx(np.pi / OMEGA, abs=2e-12)


@pytest.mark.numerics
def test_an_alarmed_step_locates_a_crossing_that_returns_within_it():
    """x = cos(2 t) rises above the level 0.999 only for |t - k pi| < acos(0.999) / 2 = 22 ms
    around each maximum. At rtol 1e-8 the steps are ~0.3 s: a step spans such an excursion, and
    where both its ends lie below the level there is no sign change, so a plain step misses it
    (it sees 3 of the 10 maxima in 10 pi s). An alarmed step is checked at 8 points of its dense
    output, ~37 ms apart, closer than the excursion's 45 ms: every one of the 10 is found, each
    event a true root (x = level, rising, at k pi - 22 ms to t_tol)."""
    level = 0.999
    half_width = math.acos(level) / OMEGA
    common = dict(levels=(level, 0.0), A=((0.0, 1.0), (-OMEGA ** 2, 0.0)))
    start = oscillator_exact(0.3)  # past the first maximum
    kwargs = dict(t0=0.3, direction=(H.RISING, 0, 1, 1), active=(True, False, False, False),
                  rtol=1e-8, atol=1e-8, max_events=20)
    plain = integrate(params(**common), start, 10 * np.pi, **kwargs)
    scanned = integrate(params(**common, alarmed=True), start, 10 * np.pi, **kwargs)
    assert len(plain["ev_t"]) < 10
    np.testing.assert_allclose(scanned["ev_t"], np.pi * np.arange(1, 11) - half_width, atol=1e-9)
    np.testing.assert_allclose(scanned["ev_y"][:, 0], level, atol=1e-8)
    assert np.all(scanned["ev_y"][:, 1] > 0)


@pytest.mark.numerics
def test_a_locked_guard_fires_when_it_leaves_zero_downwards():
    """LOCKED is FALLING, and also fires for a guard that starts exactly at 0 and goes negative
    (a locked cable whose switch state sits on its boundary): started on x = 0 with dx/dt = -w,
    a LOCKED guard on x fires at once (within t_tol of the start), a FALLING one only at the next
    falling crossing, 2 pi / w later; from x = 0 going up, LOCKED waits for the fall at pi / w."""
    kwargs = dict(active=(True, False, False, False), rtol=1e-12, atol=1e-12, max_events=1)
    down = (0.0, -OMEGA)
    locked = integrate(OSCILLATOR, down, 5.0, direction=(H.LOCKED, 0, 1, 1), **kwargs)
    falling = integrate(OSCILLATOR, down, 5.0, direction=(H.FALLING, 0, 1, 1), **kwargs)
    up = integrate(OSCILLATOR, (0.0, OMEGA), 5.0, direction=(H.LOCKED, 0, 1, 1), **kwargs)
    assert locked["code"] == H.EVENT and 0.0 < locked["t"] <= 1e-11
    assert falling["t"] == pytest.approx(2 * np.pi / OMEGA, abs=2e-12)
    assert up["t"] == pytest.approx(np.pi / OMEGA, abs=2e-12)
