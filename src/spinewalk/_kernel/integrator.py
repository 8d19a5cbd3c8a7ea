"""A generic hybrid integrator: adaptive DOP853 with dense output and guard location.

It integrates ``y' = rhs(t, y, p)`` and watches a vector of guards ``g(t, y, p)``. A guard "fires"
when it crosses zero in its direction; the integrator then locates the crossing on the 7th-order
dense output (Hairer's DOP853 interpolant), stops there and returns. What happens at an event (a
reset map, the end of the run) is the caller's business: this module knows nothing of wheels.

The model functions (all numba-compiled) come as a :class:`System`:

- ``rhs(t, y, p, dydt)`` writes the derivative into ``dydt``;
- ``guards(t, y, p, g)`` writes the guard values into ``g``, and ``guard(k, t, y, p, g)`` returns
  guard k alone, the same number (the root search needs one guard at a time; ``g`` is scratch of
  the guards' size it may write);
- ``alarm(p)`` says whether the stages evaluated since its last call saw a reason to look inside
  the step (the walker: a locked cable law that no longer held at a stage) and resets it. An
  accepted step with an alarm is scanned at ``SCAN_POINTS`` points of its dense output, so that
  the first crossing in it is the one located, also where the guard comes back before the step's
  end.

``p`` is opaque here: whatever the model functions take, passed through untouched (the walker
passes ``layout.Packed(model, data)``, whose run-state array the caller may change between calls,
e.g. after a reset). The guards' directions, which of them are watched, their running minima and
which fired come as a :class:`Watch`; the tolerances as :class:`Options`; the requested output
times and their buffer as :class:`Samples`. :func:`integrate_to_event` returns a :class:`Segment`.

The integrator polls for Ctrl-C after every accepted step (``interrupt.interrupt_pending``) and
returns ``INTERRUPTED`` with the state at the end of that step; the caller must return promptly.
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from .directions import EITHER, FALLING, LOCKED, RISING  # noqa: F401 (the integrator's codes)
from .interrupt import interrupt_pending
from .tableau import E3, E5, INTERPOLATOR_POWER, N_STAGES, N_STAGES_EXTENDED, A, B, C, D

# Step-size controller constants, as in Hairer's dop853.f and scipy.
SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0  # error estimator of order 7

# Return codes of integrate_to_event.
REACHED_END = 0
EVENT = 1
STEP_TOO_SMALL = 2
TOO_MANY_STEPS = 3
INTERRUPTED = 4  # SIGINT (Ctrl-C) arrived: stopped after an accepted step, y is the state at t

SCAN_POINTS = 8  # pieces of an alarmed step whose ends are checked for the first crossing


class System(NamedTuple):
    """The model functions of a hybrid system (module docstring): compiled functions."""

    rhs: object
    guards: object
    guard: object
    alarm: object


class Watch(NamedTuple):
    """The guards' watch state, arrays of n_guards that :func:`integrate_to_event` reads and fills."""

    direction: np.ndarray  # int: the direction in which each guard's crossing counts (RISING ...)
    active: np.ndarray  # bool: whether it is watched
    g_min: np.ndarray  # float: running minimum over the accepted step ends (updated in place)
    fired: np.ndarray  # bool: on an event, the guards that fired


class Options(NamedTuple):
    """The numerical settings of a hybrid run. :func:`integrate_to_event` reads the first five;
    ``max_steps`` is the step budget of the whole run (each call takes what is left of it) and
    ``chatter_s`` the interval within which a guard firing again counts as chattering, for the
    caller's event handling."""

    rtol: float
    atol: float
    h_max: float  # largest step [s]
    t_tol: float  # width in seconds under which a guard's root counts as located
    simultaneous_s: float  # guards whose roots lie within this of the earliest fire together
    max_steps: int
    chatter_s: float


class Samples(NamedTuple):
    """Requested output times (sorted), the buffer for the states there (a row per time), and the
    index of the next output time still to fill."""

    times: np.ndarray
    y: np.ndarray
    k: int


class Segment(NamedTuple):
    """What :func:`integrate_to_event` returns; the state at ``t`` is in the ``y`` it was given."""

    code: int  # REACHED_END, EVENT, STEP_TOO_SMALL, TOO_MANY_STEPS or INTERRUPTED
    t: float
    h: float  # the step to try next
    out_k: int  # the next output time still to fill
    n_steps: int  # accepted steps
    n_rhs: int  # right-hand side evaluations


class _Scratch(NamedTuple):
    """Work arrays of one call of :func:`integrate_to_event`."""

    K: np.ndarray  # the stages
    F: np.ndarray  # the dense output's coefficients
    f0: np.ndarray  # rhs at the step's start
    ytmp: np.ndarray
    ynew: np.ndarray  # the state at the step's end
    g0: np.ndarray  # guards at the step's start
    g1: np.ndarray  # ... and end
    g_a: np.ndarray  # ... at the ends of the piece of an alarmed step that holds a crossing
    g_b: np.ndarray
    roots: np.ndarray  # each guard's root as a fraction of the step (inf: none)
    g_work: np.ndarray  # scratch of the root search's guard(k)


@njit(cache=True, inline='always')
def rk_step(rhs, t, y, f0, h, p, K, ytmp, ynew):
    """One DOP853 step of size h from (t, y) with f0 = rhs(t, y); stages go into K[0..12]."""
    n = y.shape[0]
    for j in range(n):
        K[0, j] = f0[j]
    for s in range(1, N_STAGES):
        for j in range(n):
            acc = 0.0
            for r in range(s):
                acc += A[s, r] * K[r, j]
            ytmp[j] = y[j] + h * acc
        rhs(t + C[s] * h, ytmp, p, K[s])
    for j in range(n):
        acc = 0.0
        for r in range(N_STAGES):
            acc += B[r] * K[r, j]
        ynew[j] = y[j] + h * acc
    rhs(t + h, ynew, p, K[N_STAGES])


@njit(cache=True)
def error_norm(K, h, y, ynew, rtol, atol):
    """Hairer's combined 5th/3rd-order error estimate of a DOP853 step, scaled to the tolerance."""
    n = y.shape[0]
    e5 = 0.0
    e3 = 0.0
    for j in range(n):
        scale = atol + max(abs(y[j]), abs(ynew[j])) * rtol
        a5 = 0.0
        a3 = 0.0
        for r in range(N_STAGES + 1):
            a5 += E5[r] * K[r, j]
            a3 += E3[r] * K[r, j]
        e5 += (a5 / scale) ** 2
        e3 += (a3 / scale) ** 2
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / np.sqrt((e5 + 0.01 * e3) * n)


@njit(cache=True, inline='always')
def dense_prepare(rhs, t, y, ynew, h, p, K, ytmp, F):
    """Coefficients F of the 7th-order interpolant over an accepted step (3 extra stages)."""
    n = y.shape[0]
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        for j in range(n):
            acc = 0.0
            for r in range(s):
                acc += A[s, r] * K[r, j]
            ytmp[j] = y[j] + h * acc
        rhs(t + C[s] * h, ytmp, p, K[s])
    for j in range(n):
        dy = ynew[j] - y[j]
        F[0, j] = dy
        F[1, j] = h * K[0, j] - dy
        F[2, j] = 2.0 * dy - h * (K[N_STAGES, j] + K[0, j])
        for i in range(INTERPOLATOR_POWER - 3):
            acc = 0.0
            for r in range(N_STAGES_EXTENDED):
                acc += D[i, r] * K[r, j]
            F[3 + i, j] = h * acc


@njit(cache=True)
def dense_eval(F, y0, x, out):
    """Interpolated state at fraction x in [0, 1] of the step whose start is y0."""
    n = y0.shape[0]
    for j in range(n):
        acc = 0.0
        for i in range(INTERPOLATOR_POWER):
            acc += F[INTERPOLATOR_POWER - 1 - i, j]
            if i % 2 == 0:
                acc *= x
            else:
                acc *= 1.0 - x
        out[j] = acc + y0[j]


@njit(cache=True, inline='always')
def initial_step(rhs, t, y, f0, p, rtol, atol, h_max, ytmp, f1):
    """Hairer's starting step-size heuristic (Solving ODE I, Sec. II.4)."""
    n = y.shape[0]
    d0 = 0.0
    d1 = 0.0
    for j in range(n):
        scale = atol + abs(y[j]) * rtol
        d0 += (y[j] / scale) ** 2
        d1 += (f0[j] / scale) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, h_max)
    for j in range(n):
        ytmp[j] = y[j] + h0 * f0[j]
    rhs(t + h0, ytmp, p, f1)
    d2 = 0.0
    for j in range(n):
        scale = atol + abs(y[j]) * rtol
        d2 += ((f1[j] - f0[j]) / scale) ** 2
    d2 = np.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, h_max)


@njit(cache=True)
def _crossed(g0, g1, direction):
    if direction == RISING:
        return g0 < 0.0 and g1 >= 0.0
    if direction == FALLING:
        return g0 > 0.0 and g1 <= 0.0
    if direction == LOCKED:
        return (g0 > 0.0 and g1 <= 0.0) or (g0 == 0.0 and g1 < 0.0)
    return (g0 < 0.0 and g1 >= 0.0) or (g0 > 0.0 and g1 <= 0.0)


class _Dense(NamedTuple):
    """An accepted step [t, t + h] from state y with its dense output's coefficients F."""

    t: float
    h: float
    y: np.ndarray
    F: np.ndarray


@njit(cache=True, inline='always')
def _locate(guard, k, p, dense, bracket, work, t_tol):
    """Root of guard k on the dense output of the step, bracketed by ``bracket`` = (xa, xb, ga,
    gb): the fractions xa < xb of the step with ga = g(xa) and gb = g(xb).

    Illinois (modified regula falsi) with a bisection safeguard, stopped when the bracket is
    narrower than t_tol seconds. Returns the right end of the final bracket as a fraction of the
    step, so that the guard has already crossed (or is exactly zero) there. The caller evaluates
    the state at that same fraction: converting to a time and back would round it, and the state
    could then lie ~1e-16 on the side the guard has not crossed (a restart there would find the
    same crossing again). ``work`` = (y_work, g_work): scratch for a state and the guards.
    """
    t0, h, y0, F = dense  # out of the tuples once: numba counts a reference at each take
    y_work, g_work = work
    xa, xb, fa, fb = bracket
    side = 0
    x_tol = t_tol / abs(h)
    for _ in range(200):
        if xb - xa <= x_tol:
            break
        x = (xa * fb - xb * fa) / (fb - fa)
        if not (xa < x < xb):
            x = 0.5 * (xa + xb)
        dense_eval(F, y0, x, y_work)
        fx = guard(k, t0 + x * h, y_work, p, g_work)
        if fx == 0.0:
            return x
        if (fx > 0.0) == (fb > 0.0):
            xb = x
            fb = fx
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            xa = x
            fa = fx
            if side == -1:
                fb *= 0.5
            side = -1
    return xb


@njit(cache=True, inline='always')
def _any_crossed(active, direction, ga, gb):
    """Whether an active guard crossed between the values ga and gb, in its direction."""
    crossed = False
    for i in range(ga.shape[0]):
        if active[i] and _crossed(ga[i], gb[i], direction[i]):
            crossed = True
    return crossed


@njit(cache=True, inline='always')
def _start(system, p, watch, options, s, t, y, h):
    """The start of a call: rhs and guards at (t, y), the guards' minima, and the first step to
    try (h, or Hairer's guess for h <= 0; at most h_max). Returns (h, n_rhs)."""
    fired, g_min, g0, f0 = watch.fired, watch.g_min, s.g0, s.f0
    for i in range(fired.shape[0]):
        fired[i] = False
    n_rhs = 0
    system.rhs(t, y, p, f0)
    n_rhs += 1
    system.guards(t, y, p, g0)
    for i in range(g0.shape[0]):
        g_min[i] = min(g_min[i], g0[i])
    if h <= 0.0:
        h = initial_step(system.rhs, t, y, f0, p, options.rtol, options.atol, options.h_max,
                         s.ytmp, s.ynew)
        n_rhs += 1
    return min(h, options.h_max), n_rhs


@njit(cache=True, inline='always')
def _scan(guards, p, watch, s, dense):
    """The piece [xa, xb] of an alarmed step in which to locate: the first of SCAN_POINTS pieces
    at whose ends an active guard has crossed. Returns (crossed, xa, xb); the guards at xa and xb
    are then in ``s.g_a`` and ``s.g_b``."""
    t0, h, y0, F = dense
    g0, g1, g_a, g_b, ytmp = s.g0, s.g1, s.g_a, s.g_b, s.ytmp
    active, direction = watch.active, watch.direction
    ng = g0.shape[0]
    xa = 0.0
    xb = 1.0
    for i in range(ng):
        g_a[i] = g0[i]
    for m in range(1, SCAN_POINTS + 1):
        xb = m / SCAN_POINTS
        if m == SCAN_POINTS:
            for i in range(ng):
                g_b[i] = g1[i]
        else:
            dense_eval(F, y0, xb, ytmp)
            guards(t0 + xb * h, ytmp, p, g_b)
        if _any_crossed(active, direction, g_a, g_b):
            return True, xa, xb
        xa = xb
        for i in range(ng):
            g_a[i] = g_b[i]
    return False, xa, xb


@njit(cache=True, inline='always')
def _fire(guard, p, watch, options, s, dense, xa, xb, ga, gb):
    """Locate the active guards that crossed between xa and xb (values ga, gb) and mark those that
    fire (``watch.fired``). Returns the event's fraction of the step.

    The guards within simultaneous_s of the earliest root fire together, and the event is put at
    the LATEST of their roots, where every one of them has crossed: a guard returned before its
    own root would fire again."""
    active, direction, fired = watch.active, watch.direction, watch.fired
    roots = s.roots
    work = (s.ytmp, s.g_work)
    ng = ga.shape[0]
    x_first = np.inf
    for i in range(ng):
        roots[i] = np.inf
        if active[i] and _crossed(ga[i], gb[i], direction[i]):
            roots[i] = _locate(guard, i, p, dense, (xa, xb, ga[i], gb[i]), work, options.t_tol)
            x_first = min(x_first, roots[i])
    x_stop = x_first
    for i in range(ng):
        fired[i] = roots[i] <= x_first + options.simultaneous_s / dense.h
        if fired[i]:
            x_stop = max(x_stop, roots[i])
    return x_stop


@njit(cache=True, inline='always')
def _stop_at(guards, p, watch, s, y, x_stop, t_stop):
    """y := the state at fraction x_stop of the step (time t_stop), and the guards' minima there."""
    ytmp, g1, g_min = s.ytmp, s.g1, watch.g_min
    dense_eval(s.F, y, x_stop, ytmp)
    for j in range(y.shape[0]):
        y[j] = ytmp[j]
    guards(t_stop, y, p, g1)
    for i in range(g1.shape[0]):
        g_min[i] = min(g_min[i], g1[i])


@njit(cache=True, inline='always')  # inlined: passing the model's functions on to a call defeats caching
def integrate_to_event(system, p, watch, options, t, y, t_end, h, samples, max_steps):
    """Integrate from (t, y) until t_end or the first active guard crossing, whichever comes first.

    ``system`` holds the model functions, ``watch`` the guards' directions and which are watched
    (their running minima are updated and, on an event, the guards that fired marked),
    ``options`` the tolerances, largest step, root width and simultaneity; ``h`` is the step to
    try first (0 lets the integrator choose); ``samples`` the requested output times, their
    buffer and the next index to fill (outputs up to the stop time are filled); ``max_steps``
    the accepted steps allowed in this call. Returns a :class:`Segment`; ``y`` is overwritten
    with the state at its ``t``.

    The loop over accepted steps is kept whole: it runs at every step, on work arrays held in
    local variables, since numba reference-counts an array each time it is taken out of a tuple
    (split into helpers that took the work arrays as one tuple, the integrator's own cost per
    step grew by a quarter on a trivial system). What only events need (:func:`_scan`,
    :func:`_fire`, :func:`_stop_at`) and the start (:func:`_start`) are apart.
    """
    n = y.shape[0]
    ng = watch.direction.shape[0]
    direction, active, g_min, fired = watch
    out_times, out_y, out_k = samples
    rtol, atol, h_max = options.rtol, options.atol, options.h_max
    K = np.empty((N_STAGES_EXTENDED, n))
    F = np.empty((INTERPOLATOR_POWER, n))
    f0 = np.empty(n)
    ytmp = np.empty(n)
    ynew = np.empty(n)
    g0 = np.empty(ng)
    g1 = np.empty(ng)
    s = _Scratch(K, F, f0, ytmp, ynew, g0, g1, np.empty(ng), np.empty(ng), np.empty(ng),
                 np.empty(ng))
    h, n_rhs = _start(system, p, watch, options, s, t, y, h)
    n_steps = 0
    while n_steps < max_steps:
        if t >= t_end:
            return Segment(REACHED_END, t, h, out_k, n_steps, n_rhs)
        min_step = 10.0 * (np.nextafter(t, np.inf) - t)
        # One accepted step.
        rejected = False
        while True:
            if h < min_step:
                return Segment(STEP_TOO_SMALL, t, h, out_k, n_steps, n_rhs)
            step = h
            last = False
            if t + step >= t_end:
                step = t_end - t
                last = True
            system.alarm(p)  # only this attempt's stages count
            rk_step(system.rhs, t, y, f0, step, p, K, ytmp, ynew)
            n_rhs += N_STAGES
            err = error_norm(K, step, y, ynew, rtol, atol)
            if err < 1.0:  # NaN compares false and is rejected
                if err == 0.0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                if not last:
                    h = min(step * factor, h_max)
                break
            factor = MIN_FACTOR
            if err == err:
                factor = max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
            h = step * factor
            rejected = True
        n_steps += 1
        t_new = t_end if last else t + step
        alarmed = system.alarm(p)

        system.guards(t_new, ynew, p, g1)
        any_cross = _any_crossed(active, direction, g0, g1)
        need_output = out_k < out_times.shape[0] and out_times[out_k] <= t_new
        if any_cross or need_output or alarmed:
            dense_prepare(system.rhs, t, y, ynew, step, p, K, ytmp, F)
            n_rhs += N_STAGES_EXTENDED - N_STAGES - 1

        # The piece [xa, xb] of the step in which to locate: the whole step, or for an alarmed
        # step the first of SCAN_POINTS pieces at whose ends an active guard has crossed.
        xa = 0.0
        xb = 1.0
        ga = g0  # views, not copies: the guards at xa and xb
        gb = g1
        if alarmed:
            ga = s.g_a
            gb = s.g_b
            piece, xa, xb = _scan(system.guards, p, watch, s, _Dense(t, step, y, F))
            if piece:
                any_cross = True

        t_stop = t_new
        x_stop = 1.0
        if any_cross:
            x_stop = _fire(system.guard, p, watch, options, s, _Dense(t, step, y, F), xa, xb, ga, gb)
            t_stop = t_new if x_stop >= 1.0 else t + x_stop * step
        while out_k < out_times.shape[0] and out_times[out_k] <= t_stop:
            dense_eval(F, y, (out_times[out_k] - t) / step, out_y[out_k])
            out_k += 1
        if any_cross:
            _stop_at(system.guards, p, watch, s, y, x_stop, t_stop)
            return Segment(EVENT, t_stop, h, out_k, n_steps, n_rhs)

        for i in range(ng):
            g0[i] = g1[i]
            g_min[i] = min(g_min[i], g1[i])
        for j in range(n):
            y[j] = ynew[j]
            f0[j] = K[N_STAGES, j]
        t = t_new
        if interrupt_pending():
            return Segment(INTERRUPTED, t, h, out_k, n_steps, n_rhs)
    return Segment(TOO_MANY_STEPS, t, h, out_k, n_steps, n_rhs)
