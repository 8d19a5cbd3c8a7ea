"""The return map of the hybrid flow with its exact Jacobian (variational equations + saltation).

``flow_map`` runs the walker from a state for ``n_front`` front forward touchdowns, like
``run.simulate_kernel`` with ``stop_after_front_steps``, and optionally carries the sensitivity
``Phi = dy(t)/dy(0)`` of the eight mechanical coordinates along:

- between events ``Phi' = A(t) Phi``, ``A = df/dy`` by complex-step differentiation of the compiled
  ``walker.rhs`` (exact to rounding: no subtraction, step 1e-20); the augmented state is
  ``[y (NY), Phi (8x8, row-major)]`` and integrated by the same DOP853 with the same error control
  (so Phi's own error is controlled too);
- at a touchdown (reset R, guard g = theta_i - (phi + alpha0)) the saltation matrix
  ``S = dR/dy + (f+ - dR/dy f-) dg/dy / (dg/dy f-)``, with dR/dy of the impact map in closed form
  (``reset_jacobian``); at the last front touchdown the projection onto the section,
  ``dR/dy (I - f- dg/dy / (dg/dy f-))``;
- at a tension-only cable turning taut or slack (guard: its stretch) ``S = I + (f+ - f-) dg/dy /
  (dg/dy f-)`` (the force jumps by c dD/dt); at a clip switch (k s + c dD/dt = 0) f is continuous and
  S = I.

Section border: when the rear wheel's touchdown comes right after the front's final one (within
``ext_angle / dtheta_r`` seconds), the run goes on to it, applies it, and flows *backwards* with the
new stance to the section theta_f = phi - pi/N: the rear wheel is then described after its impact
(theta_r a little below its stance range), continuously with the case where it lands just before
the front (docs/gait.md, "Simultaneous touchdowns").

The run state (stance feet, last-step times) is touched only by ``_new_run_state``, ``_feet`` and
``_mark_step`` below; ``p`` is otherwise passed on to the walker's functions unread.
"""

import numpy as np
from numba import njit

from . import integrator as hybrid
from .impact import half_inertia, impact_reset
from .integrator import integrate_to_event
from .layout import (
    CAUSE_INTERRUPTED,
    CHATTER_S,
    D_FEET,
    D_LAST_STEP,
    DIVERGED,
    EV_COLS,
    EV_DIR,
    EV_T,
    EV_WHEEL,
    FRONT,
    G_BACK_F,
    G_BACK_R,
    G_CLIP,
    G_LIFT_F,
    G_LIFT_R,
    G_SLACK,
    G_TOUCH_R,
    GUARD_DIRECTION,
    N_GUARDS,
    NY,
    P_ALPHA0,
    P_LN,
    P_R,
    REAR,
    WALKING,
    Packed,
)
from .walker import cable_lengths, mechanics_full, rhs, stage_alarm, strokes
from .witness import guard, guards, judge, judge_new_stance, judge_touchdown, watch_switches

NV = 8  # coordinates the sensitivity covers: y[0:8] (the damping quadrature y[8] feeds nothing)
N_AUG = NY + NV * NV
COMPLEX_STEP = 1e-20  # imaginary step of the complex-step derivative (any tiny value is exact)
HALF_PI = 0.5 * np.pi
# Relative stretch at which a cable's taut side is evaluated (then extrapolated to 0): small enough
# that k eps D stays below c dD/dt at any switch that is not grazing, large against rounding.
TAUT_EPS = 1e-10

# Return codes besides the run's outcome (cause): done, or the rear touchdown that the border
# rule waited for did not come in time (the wheels then stepped unequally).
DONE = -4
NO_REAR_TOUCHDOWN = -6  # (-5 is the kernel's CAUSE_INTERRUPTED)


# ---- run state: the only code that knows where it lives ----------------------------------------


@njit(cache=True)
def _new_run_state(p_in, feet, t0):
    data = p_in.data.copy()
    for j in range(4):
        data[D_FEET + j] = feet[j]
    data[D_LAST_STEP] = t0
    data[D_LAST_STEP + 1] = t0
    return Packed(p_in.model, data)


@njit(cache=True)
def _feet(p):
    return p.data[D_FEET:D_FEET + 4].copy()


@njit(cache=True)
def _mark_step(p, half, t):
    p.data[D_LAST_STEP + half] = t


# ---- derivatives of the smooth parts -----------------------------------------------------------


@njit(cache=True)
def rhs_jacobian(t, y, p, A):
    """A = df/dy (NV x NV) of ``walker.rhs`` at y, by complex steps (one complex rhs per column)."""
    yc = np.empty(NY, dtype=np.complex128)
    fc = np.empty(NY, dtype=np.complex128)
    for j in range(NV):
        for i in range(NY):
            yc[i] = y[i]
        yc[j] += 1j * COMPLEX_STEP
        rhs(t, yc, p, fc)
        for i in range(NV):
            A[i, j] = fc[i].imag / COMPLEX_STEP


@njit(cache=True)
def stretch_gradient(t, y, p, cable):
    """d(stretch of ``cable``)/dy (NV), by complex steps through ``walker.mechanics_full`` (the
    stretch D - l_n - u includes the stroke, which follows theta_f under the phase controller)."""
    out = np.zeros(NV)
    yc = np.empty(NY, dtype=np.complex128)
    for j in range(4):  # the stretch depends on the angles only
        for i in range(NY):
            yc[i] = y[i]
        yc[j] += 1j * COMPLEX_STEP
        out[j] = mechanics_full(t, yc, p)[5][cable].imag / COMPLEX_STEP
    return out


@njit(cache=True)
def aug_rhs(t, Y, p, dY):
    """The walker's rhs, and Phi' = A Phi when Y carries the sensitivity (len(Y) == N_AUG)."""
    rhs(t, Y, p, dY)
    if Y.shape[0] > NY:
        A = np.empty((NV, NV))
        rhs_jacobian(t, Y, p, A)
        for i in range(NV):
            for j in range(NV):
                acc = 0.0
                for k in range(NV):
                    acc += A[i, k] * Y[NY + k * NV + j]
                dY[NY + i * NV + j] = acc


@njit(cache=True)
def aug_rhs_backward(t, Y, p, dY):
    """``aug_rhs`` in reversed time (s = -t): integrating it forward in s flows backwards."""
    aug_rhs(-t, Y, p, dY)
    for i in range(Y.shape[0]):
        dY[i] = -dY[i]


@njit(cache=True)
def _flow(t, y, p):
    f = np.empty(NY)
    rhs(t, y, p, f)
    return f[:NV].copy()


@njit(cache=True)
def reset_jacobian(y, p, half, step):
    """dR/dy (NV x NV) of the touchdown of ``half`` at y (the other half is unchanged)."""
    theta, gamma, omega, nu = y[2 * half], y[2 * half + 1], y[4 + 2 * half], y[5 + 2 * half]
    D = np.eye(NV)
    R = p.model[P_R]
    theta_n = theta - 2.0 * step * p.model[P_ALPHA0]
    M = half_inertia(theta, gamma, p)
    dMs = (0.5 * (half_inertia(theta + HALF_PI, gamma, p) - half_inertia(theta - HALF_PI, gamma, p)),
           0.5 * (half_inertia(theta, gamma + HALF_PI, p) - half_inertia(theta, gamma - HALF_PI, p)))
    J = np.zeros((2, 4))
    J[0, 0] = 1.0
    J[1, 1] = 1.0
    J[0, 2] = R * (np.cos(theta) - np.cos(theta_n))
    J[1, 2] = -R * (np.sin(theta) - np.sin(theta_n))
    dJs = (np.zeros((2, 4)), np.zeros((2, 4)))
    dJs[0][0, 2] = R * (np.sin(theta_n) - np.sin(theta))
    dJs[0][1, 2] = R * (np.cos(theta_n) - np.cos(theta))
    Minv = np.linalg.inv(M)
    Xi = np.linalg.inv(J @ Minv @ J.T)
    B = Minv @ J.T @ Xi @ J
    rows = (2 * half, 4 + 2 * half, 5 + 2 * half)  # theta, omega, nu of this half
    cols = (2 * half, 2 * half + 1, 4 + 2 * half, 5 + 2 * half)  # theta, gamma, omega, nu
    for r in range(3):
        for c in range(4):
            D[rows[r], cols[c]] = 0.0
    D[rows[0], cols[0]] = 1.0  # theta+ = theta - 2 step alpha0
    for r in range(2):
        for c in range(2):
            D[rows[1 + r], cols[2 + c]] = (1.0 if r == c else 0.0) - B[2 + r, 2 + c]
    for a in range(2):
        dM = dMs[a]
        dJ = dJs[a]
        dMinv = -Minv @ dM @ Minv
        dX = dJ @ Minv @ J.T + J @ dMinv @ J.T + J @ Minv @ dJ.T
        dXi = -Xi @ dX @ Xi
        dB = (dMinv @ J.T @ Xi @ J + Minv @ dJ.T @ Xi @ J + Minv @ J.T @ dXi @ J
              + Minv @ J.T @ Xi @ dJ)
        for r in range(2):
            D[rows[1 + r], cols[a]] = -(dB[2 + r, 2] * omega + dB[2 + r, 3] * nu)
    return D


# ---- saltation ---------------------------------------------------------------------------------


@njit(cache=True)
def _apply(S, Y):
    """Phi <- S Phi in the augmented state."""
    Phi = np.empty((NV, NV))
    for i in range(NV):
        for j in range(NV):
            Phi[i, j] = Y[NY + i * NV + j]
    out = S @ Phi
    for i in range(NV):
        for j in range(NV):
            Y[NY + i * NV + j] = out[i, j]


@njit(cache=True)
def touchdown_saltation(t, y_minus, y_plus, p_minus, p_plus, half, step, final):
    """Saltation matrix of a touchdown (``final``: the projection onto the section instead)."""
    dR = reset_jacobian(y_minus, p_minus, half, step)
    f_minus = _flow(t, y_minus, p_minus)
    rate = f_minus[2 * half]  # dg/dy f- with g = theta_half - (phi + alpha0)
    if final:
        P = np.eye(NV)
        for i in range(NV):
            P[i, 2 * half] -= f_minus[i] / rate
        return dR @ P
    f_plus = _flow(t, y_plus, p_plus)
    jump = f_plus - dR @ f_minus
    S = dR.copy()
    for i in range(NV):
        S[i, 2 * half] += jump[i] / rate
    return S


@njit(cache=True)
def cable_saltation(t, y, p, cable):
    """Saltation matrix where tension-only ``cable`` turns taut or slack (stretch = 0) at y.

    The two sides of the switch are the flows with the cable slack and taut at the same state: the
    cable's natural length put just above its length less the stroke (slack: the force is 0
    whatever the stretch), and the taut flow at zero stretch extrapolated from stretches eps D and
    2 eps D (the accelerations are linear in the force, the force in the stretch), so that only
    the cable's switch differs.
    """
    grad = stretch_gradient(t, y, p, cable)
    D = cable_lengths(y, p)[cable]
    u = strokes(t, y, p)[0][cable]
    q = Packed(p.model.copy(), p.data)  # a model with this cable's natural length moved
    q.model[P_LN + cable] = D * (1.0 + TAUT_EPS) - u
    f_slack = _flow(t, y, q)
    q.model[P_LN + cable] = D * (1.0 - TAUT_EPS) - u
    f_1 = _flow(t, y, q)
    q.model[P_LN + cable] = D * (1.0 - 2.0 * TAUT_EPS) - u
    f_taut = 2.0 * f_1 - _flow(t, y, q)
    f = _flow(t, y, p)
    rate = grad @ f  # d stretch / dt: > 0 turning taut
    if rate > 0.0:
        f_minus, f_plus = f_slack, f_taut
    else:
        f_minus, f_plus = f_taut, f_slack
    S = np.eye(NV)
    if rate == 0.0:
        return S
    for i in range(NV):
        for j in range(NV):
            S[i, j] += (f_plus[i] - f_minus[i]) * grad[j] / rate
    return S


@njit(cache=True)
def section_projection(t, y, p, half):
    """I - f e_theta^T / f_theta: the projection along the flow onto theta_half = const."""
    f = _flow(t, y, p)
    P = np.eye(NV)
    for i in range(NV):
        P[i, 2 * half] -= f[i] / f[2 * half]
    return P


# ---- the map -----------------------------------------------------------------------------------


@njit(cache=True)
def flow_map(p_model, feet0, y0, with_jacobian, n_front, t_end, rtol, atol, h_max, t_tol,
             simultaneous_s, stop_on_lift_off, ext_angle, max_events, max_steps):
    """n_front iterates of the return map from (y0, feet0) at t = 0, with the section border rule.

    Returns (outcome, cause, t_final, y_final, feet_final, events, n_events, Phi, g_min,
    n_unlocated, extended, n_steps, n_rhs). ``cause`` is DONE on success, NO_REAR_TOUCHDOWN where
    the border rule's rear touchdown did not come, else as in ``run.simulate_kernel``. ``Phi`` is
    dy_final/dy0 (NV x NV) when ``with_jacobian``, else the identity. ``n_unlocated`` counts
    cable switches left unlocated (chattering cables, whose guard is switched off): Phi misses
    their saltation. ``extended`` is True when the border rule applied.
    """
    p = _new_run_state(p_model, feet0, 0.0)
    n_y = N_AUG if with_jacobian else NY
    Y = np.zeros(n_y)
    for j in range(NY):
        Y[j] = y0[j]
    if with_jacobian:
        for j in range(NV):
            Y[NY + j * NV + j] = 1.0
    events = np.empty((max_events, EV_COLS))
    direction = GUARD_DIRECTION.copy()
    active = np.ones(N_GUARDS, dtype=np.bool_)
    watch_switches(active, p, False)  # no work integrated here: the power guards stay off
    last_switch = np.full(N_GUARDS, -np.inf)
    fired = np.zeros(N_GUARDS, dtype=np.bool_)
    g_min = np.full(N_GUARDS, np.inf)
    g = np.empty(N_GUARDS)
    out_times = np.empty(0)
    out_y = np.empty((0, n_y))
    lift_off_t = np.nan
    lift_off_wheel = -1
    n_events = 0
    n_steps = 0
    n_rhs = 0
    n_unlocated = 0
    t = 0.0
    h = 0.0
    outcome = WALKING
    cause = -1
    n_front_steps = 0
    extended = False
    guards(t, Y, p, g)
    for i in range(N_GUARDS):
        g_min[i] = g[i]

    while True:
        if lift_off_wheel >= 0:
            active[G_LIFT_R] = False
            active[G_LIFT_F] = False
        code, t, h, _, ns, nr = integrate_to_event(
            aug_rhs, guards, guard, stage_alarm, direction, active, t, Y, t_end, h, p, rtol, atol, h_max, t_tol,
            simultaneous_s, out_times, out_y, 0, g_min, fired, max_steps - n_steps)
        n_steps += ns
        n_rhs += nr
        if code == hybrid.REACHED_END:
            break
        if code == hybrid.INTERRUPTED:
            cause = CAUSE_INTERRUPTED
            break
        finite = True
        for j in range(n_y):
            if not np.isfinite(Y[j]):
                finite = False
        if code != hybrid.EVENT or not finite:
            outcome = DIVERGED
            cause = -2
            break
        outcome, cause, lift_off_t, lift_off_wheel = judge(
            fired, t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
        if outcome != WALKING:
            break
        for j in range(G_SLACK, N_GUARDS):
            if fired[j]:
                if t - last_switch[j] < CHATTER_S:
                    active[j] = False
                    n_unlocated += 1
                last_switch[j] = t
                if with_jacobian and j < G_CLIP:
                    _apply(cable_saltation(t, Y, p, j - G_SLACK), Y)
        reset = False
        for h_ in range(2):
            for step in (1, -1):
                gi = (G_TOUCH_R if step == 1 else G_BACK_R) + h_
                if not fired[gi]:
                    continue
                if n_events >= max_events:
                    outcome = DIVERGED
                    cause = -3
                    break
                final = step == 1 and h_ == FRONT and n_front_steps + 1 >= n_front
                y_minus = Y[:NY].copy()
                p_minus = Packed(p.model, p.data.copy())
                impact_reset(Y, p, h_, step, events[n_events])
                events[n_events, EV_T] = t
                n_events += 1
                reset = True
                if with_jacobian:
                    _apply(touchdown_saltation(t, y_minus, Y, p_minus, p, h_, step, final), Y)
                watch_switches(active, p, False)
                outcome, cause, n_front_steps = judge_touchdown(
                    Y, p, h_, step, gi, t, outcome, cause, n_front_steps)
        if outcome != WALKING:
            break
        if reset:
            outcome, cause, lift_off_t, lift_off_wheel = judge_new_stance(
                t, Y, p, g, g_min, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
            if outcome != WALKING:
                break
        if n_front_steps >= n_front:
            cause = DONE
            break

    if outcome == WALKING and cause == DONE:
        n_rear = 0
        n_front_ev = 0
        for i in range(n_events):
            if events[i, EV_DIR] == 1:
                if events[i, EV_WHEEL] == REAR:
                    n_rear += 1
                else:
                    n_front_ev += 1
        if n_rear == n_front_ev - 1 and Y[4] > 0.0 and ext_angle > 0.0:
            cause, t, extended, n_events = _border_rule(
                Y, p, t, with_jacobian, rtol, atol, h_max, t_tol, simultaneous_s, ext_angle,
                events, n_events, g_min, direction, fired)
    Phi = np.eye(NV)
    if with_jacobian:
        for i in range(NV):
            for j in range(NV):
                Phi[i, j] = Y[NY + i * NV + j]
    return (outcome, cause, t, Y[:NY].copy(), _feet(p), events, n_events, Phi, g_min,
            n_unlocated, extended, n_steps, n_rhs)


@njit(cache=True)
def _border_rule(Y, p, t, with_jacobian, rtol, atol, h_max, t_tol, simultaneous_s, ext_angle,
                 events, n_events, g_min, direction, fired):
    """After the final front touchdown: wait at most ext_angle / dtheta_r for the rear's, apply it
    and flow back to the section. Returns (cause, t, extended, n_events)."""
    n_y = Y.shape[0]
    out_times = np.empty(0)
    out_y = np.empty((0, n_y))
    t_front = t
    active = np.zeros(N_GUARDS, dtype=np.bool_)
    active[G_TOUCH_R] = True
    code, t, h, _, ns, nr = integrate_to_event(
        aug_rhs, guards, guard, stage_alarm, direction, active, t, Y, t + ext_angle / Y[4], 0.0, p, rtol, atol,
        h_max, t_tol, simultaneous_s, out_times, out_y, 0, g_min, fired, 100000)
    if code == hybrid.INTERRUPTED:
        return CAUSE_INTERRUPTED, t, False, n_events
    if code != hybrid.EVENT or not fired[G_TOUCH_R]:
        return NO_REAR_TOUCHDOWN, t_front, False, n_events
    y_minus = Y[:NY].copy()
    p_minus = Packed(p.model, p.data.copy())
    impact_reset(Y, p, REAR, 1, events[n_events])
    events[n_events, EV_T] = t
    n_events += 1
    _mark_step(p, REAR, t)
    if with_jacobian:
        _apply(touchdown_saltation(t, y_minus, Y, p_minus, p, REAR, 1, False), Y)
    # Backwards (in s = -t) to theta_f = phi - pi/N, watching only that guard (falling).
    active[G_TOUCH_R] = False
    active[G_BACK_F] = True
    back = direction.copy()
    back[G_BACK_F] = hybrid.FALLING
    code, s, h, _, ns, nr = integrate_to_event(
        aug_rhs_backward, guards, guard, stage_alarm, back, active, -t, Y, -t_front + (t - t_front), 0.0,
        p, rtol, atol, h_max, t_tol, simultaneous_s, out_times, out_y, 0, g_min, fired, 100000)
    if code == hybrid.INTERRUPTED:
        return CAUSE_INTERRUPTED, t, False, n_events
    if code != hybrid.EVENT:
        return NO_REAR_TOUCHDOWN, t_front, False, n_events
    if with_jacobian:
        _apply(section_projection(-s, Y[:NY], p, FRONT), Y)
    return DONE, -s, True, n_events
