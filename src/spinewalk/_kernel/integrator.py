"""A generic hybrid integrator: adaptive DOP853 with dense output and guard location.

It integrates ``y' = rhs(t, y, p)`` and watches a vector of guards ``g(t, y, p)``. A guard "fires"
when it crosses zero in its direction; the integrator then locates the crossing on the 7th-order
dense output (Hairer's DOP853 interpolant), stops there and returns. What happens at an event (a
reset map, the end of the run) is the caller's business: this module knows nothing of wheels.

Calling convention of the model functions (all numba-compiled):

- ``rhs(t, y, p, dydt)`` writes the derivative into ``dydt``;
- ``guards(t, y, p, g)`` writes the guard values into ``g``, and ``guard(k, t, y, p)`` returns
  guard k alone, the same number (the root search needs one guard at a time);
- ``alarm(p)`` says whether the stages evaluated since its last call saw a reason to look inside
  the step (the walker: a locked cable law that no longer held at a stage) and resets it. An
  accepted step with an alarm is scanned at ``SCAN_POINTS`` points of its dense output, so that
  the first crossing in it is the one located, also where the guard comes back before the step's
  end.

``p`` is opaque here: whatever the model functions take, passed through untouched (the walker
passes ``layout.Packed(model, data)``, whose run-state array the caller may change between calls,
e.g. after a reset).

The integrator polls for Ctrl-C after every accepted step (``interrupt.interrupt_pending``) and
returns ``INTERRUPTED`` with the state at the end of that step; the caller must return promptly.
"""

import numpy as np
from numba import njit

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

RISING = 1
FALLING = -1
EITHER = 0
LOCKED = 2  # falling, or leaving exactly 0 downwards: a guard that must stay > 0

SCAN_POINTS = 8  # pieces of an alarmed step whose ends are checked for the first crossing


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


@njit(cache=True, inline='always')
def _locate(guard, k, t0, h, y0, F, p, xa, xb, ga, gb, y_work, t_tol):
    """Root of guard k on the dense output of the step [t0, t0 + h], bracketed by the fractions
    xa < xb of the step with ga = g(xa) and gb = g(xb).

    Illinois (modified regula falsi) with a bisection safeguard, stopped when the bracket is
    narrower than t_tol seconds. Returns the right end of the final bracket as a fraction of the
    step, so that the guard has already crossed (or is exactly zero) there. The caller evaluates
    the state at that same fraction: converting to a time and back would round it, and the state
    could then lie ~1e-16 on the side the guard has not crossed (a restart there would find the
    same crossing again).
    """
    fa = ga
    fb = gb
    side = 0
    x_tol = t_tol / abs(h)
    for _ in range(200):
        if xb - xa <= x_tol:
            break
        x = (xa * fb - xb * fa) / (fb - fa)
        if not (xa < x < xb):
            x = 0.5 * (xa + xb)
        dense_eval(F, y0, x, y_work)
        fx = guard(k, t0 + x * h, y_work, p)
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


@njit(cache=True, inline='always')  # inlined: passing the model's functions on to a call defeats caching
def integrate_to_event(rhs, guards, guard, alarm, direction, active, t, y, t_end, h, p, rtol, atol, h_max,
                       t_tol, simultaneous_s, out_times, out_y, out_k, g_min, fired, max_steps):
    """Integrate from (t, y) until t_end or the first active guard crossing, whichever comes first.

    Parameters
    ----------
    direction, active : int array, bool array (n_guards)
        Crossing direction of each guard (RISING, FALLING, EITHER) and whether it is watched.
    h : float
        Step to try first (0 lets the integrator choose).
    t_tol : float
        Width in seconds under which a guard's root is considered located.
    simultaneous_s : float
        Guards whose roots lie within this many seconds of the earliest fire together; the event
        is at the latest of their roots, where all of them have crossed.
    out_times, out_y, out_k : arrays, int
        Requested output times (sorted), the buffer for the states there, and the index of the next
        output time still to fill. Outputs up to the stop time are filled.
    g_min : float array (n_guards)
        Running minimum of every guard over the accepted step ends (updated in place).
    fired : bool array (n_guards)
        On an event, the guards that fired.

    Returns
    -------
    (code, t, h_next, out_k, n_steps, n_rhs); ``y`` is overwritten with the state at ``t``.
    """
    n = y.shape[0]
    ng = direction.shape[0]
    K = np.empty((N_STAGES_EXTENDED, n))
    F = np.empty((INTERPOLATOR_POWER, n))
    f0 = np.empty(n)
    ytmp = np.empty(n)
    ynew = np.empty(n)
    g0 = np.empty(ng)
    g1 = np.empty(ng)
    g_a = np.empty(ng)
    g_b = np.empty(ng)
    roots = np.empty(ng)
    for i in range(ng):
        fired[i] = False

    n_rhs = 0
    rhs(t, y, p, f0)
    n_rhs += 1
    guards(t, y, p, g0)
    for i in range(ng):
        g_min[i] = min(g_min[i], g0[i])
    if h <= 0.0:
        h = initial_step(rhs, t, y, f0, p, rtol, atol, h_max, ytmp, ynew)
        n_rhs += 1
    h = min(h, h_max)

    n_steps = 0
    while n_steps < max_steps:
        if t >= t_end:
            return REACHED_END, t, h, out_k, n_steps, n_rhs
        min_step = 10.0 * (np.nextafter(t, np.inf) - t)
        # One accepted step.
        rejected = False
        while True:
            if h < min_step:
                return STEP_TOO_SMALL, t, h, out_k, n_steps, n_rhs
            step = h
            last = False
            if t + step >= t_end:
                step = t_end - t
                last = True
            alarm(p)  # only this attempt's stages count
            rk_step(rhs, t, y, f0, step, p, K, ytmp, ynew)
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
        alarmed = alarm(p)

        guards(t_new, ynew, p, g1)
        any_cross = False
        for i in range(ng):
            if active[i] and _crossed(g0[i], g1[i], direction[i]):
                any_cross = True
        need_output = out_k < out_times.shape[0] and out_times[out_k] <= t_new
        if any_cross or need_output or alarmed:
            dense_prepare(rhs, t, y, ynew, step, p, K, ytmp, F)
            n_rhs += N_STAGES_EXTENDED - N_STAGES - 1

        # The piece [xa, xb] of the step in which to locate: the whole step, or for an alarmed
        # step the first of SCAN_POINTS pieces at whose ends an active guard has crossed.
        xa = 0.0
        xb = 1.0
        ga = g0  # views, not copies: the guards at xa and xb
        gb = g1
        if alarmed:
            ga = g_a
            gb = g_b
            for i in range(ng):
                g_a[i] = g0[i]
            for m in range(1, SCAN_POINTS + 1):
                xb = m / SCAN_POINTS
                if m == SCAN_POINTS:
                    for i in range(ng):
                        g_b[i] = g1[i]
                else:
                    dense_eval(F, y, xb, ytmp)
                    guards(t + xb * step, ytmp, p, g_b)
                piece = False
                for i in range(ng):
                    if active[i] and _crossed(g_a[i], g_b[i], direction[i]):
                        piece = True
                if piece:
                    any_cross = True
                    break
                xa = xb
                for i in range(ng):
                    g_a[i] = g_b[i]

        t_stop = t_new
        x_stop = 1.0
        if any_cross:
            # Roots as fractions of the step. The guards within simultaneous_s of the earliest
            # root fire together, and the event is put at the LATEST of their roots, where every
            # one of them has crossed: a guard returned before its own root would fire again.
            x_first = np.inf
            for i in range(ng):
                roots[i] = np.inf
                if active[i] and _crossed(ga[i], gb[i], direction[i]):
                    roots[i] = _locate(guard, i, t, step, y, F, p, xa, xb, ga[i], gb[i],
                                       ytmp, t_tol)
                    x_first = min(x_first, roots[i])
            x_stop = x_first
            for i in range(ng):
                fired[i] = roots[i] <= x_first + simultaneous_s / step
                if fired[i]:
                    x_stop = max(x_stop, roots[i])
            t_stop = t_new if x_stop >= 1.0 else t + x_stop * step

        while out_k < out_times.shape[0] and out_times[out_k] <= t_stop:
            dense_eval(F, y, (out_times[out_k] - t) / step, out_y[out_k])
            out_k += 1

        if any_cross:
            dense_eval(F, y, x_stop, ytmp)
            for j in range(n):
                y[j] = ytmp[j]
            guards(t_stop, y, p, g1)
            for i in range(ng):
                g_min[i] = min(g_min[i], g1[i])
            return EVENT, t_stop, h, out_k, n_steps, n_rhs

        for i in range(ng):
            g0[i] = g1[i]
            g_min[i] = min(g_min[i], g1[i])
        for j in range(n):
            y[j] = ynew[j]
            f0[j] = K[N_STAGES, j]
        t = t_new
        if interrupt_pending():
            return INTERRUPTED, t, h, out_k, n_steps, n_rhs
    return TOO_MANY_STEPS, t, h, out_k, n_steps, n_rhs
