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

Each event goes to the walker's event routine (``events.handle_event``), the run's own; after it
the map applies that event's saltation matrices, in the order of the switches and resets, from
the event's state and the states the routine recorded around each reset (``events.Resets``).
The map's cables keep their free force law (no locked regimes) and it integrates no actuator work.

The run state (stance feet, last-step times) is touched here only by ``_new_run_state``, ``_feet``
and ``_mark_step`` below; ``p`` is otherwise passed on to the walker's functions unread.
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from . import integrator as hybrid
from .events import Counts, Rules, handle_event, new_loop
from .ground import start_normals
from .impact import half_inertia, impact_reset
from .integrator import Samples, System, Watch, integrate_to_event
from .layout import (
    D_FEET,
    D_LAST_STEP,
    DGAMMA,
    DTH_R,
    DTHETA,
    EV_DIR,
    EV_T,
    EV_WHEEL,
    FORWARD,
    FRONT,
    G_BACK_F,
    G_CLIP,
    G_LIFT_F,
    G_LIFT_R,
    G_SLACK,
    G_TOUCH_R,
    GAMMA,
    N_FEET,
    N_GUARDS,
    N_MECH,
    N_Q,
    NO_HALF,
    NY,
    P_ALPHA0,
    P_LN,
    P_R,
    REAR,
    THETA,
    WALKING,
    EndCause,
    Packed,
)
from .walker import cable_lengths, mechanics_full, rhs, stage_alarm, strokes
from .witness import Fate, guard, guards

NV = N_MECH  # coordinates the sensitivity covers: y[:NV] (the damping quadrature feeds nothing)
N_AUG = NY + NV * NV
COMPLEX_STEP = 1e-20  # imaginary step of the complex-step derivative (any tiny value is exact)
HALF_PI = 0.5 * np.pi
# Relative stretch at which a cable's taut side is evaluated (then extrapolated to 0): small enough
# that k eps D stays below c dD/dt at any switch that is not grazing, large against rounding.
TAUT_EPS = 1e-10
BORDER_MAX_STEPS = 100_000  # step budget of each of the border rule's two integrations


class MapResult(NamedTuple):
    """What :func:`flow_map` returns."""

    outcome: int  # layout: WALKING ...
    cause: int  # FRONT_STEPS on success, NO_REAR_TOUCHDOWN, else as run.simulate_kernel's
    t_final: float
    y_final: np.ndarray  # NY
    feet_final: np.ndarray  # layout.D_FEET's order
    events: np.ndarray  # the touchdown records: the first n_events rows
    n_events: int
    Phi: np.ndarray  # dy_final/dy0 (NV x NV) with the Jacobian, else the identity
    g_min: np.ndarray
    n_unlocated: int  # cable switches left unlocated (chattering): Phi misses their saltation
    extended: bool  # the border rule applied
    n_steps: int
    n_rhs: int


# ---- run state: the only code that knows where it lives ----------------------------------------


@njit(cache=True)
def _new_run_state(p_in, feet, t0):
    data = p_in.data.copy()
    for j in range(N_FEET):
        data[D_FEET + j] = feet[j]
    data[D_LAST_STEP + REAR] = t0
    data[D_LAST_STEP + FRONT] = t0
    q = Packed(p_in.model, data)
    start_normals(q)  # the step terrain's offsets come with p_in's run state
    return q


@njit(cache=True)
def _feet(p):
    return p.data[D_FEET:D_FEET + N_FEET].copy()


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
    for j in range(N_Q):  # the stretch depends on the coordinates only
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
    theta, gamma, omega, nu = y[THETA[half]], y[GAMMA[half]], y[DTHETA[half]], y[DGAMMA[half]]
    D = np.eye(NV)
    R = p.model[P_R]
    theta_n = theta - 2.0 * step * p.model[P_ALPHA0]
    M = half_inertia(theta, gamma, p, half)
    dMs = (0.5 * (half_inertia(theta + HALF_PI, gamma, p, half)
                  - half_inertia(theta - HALF_PI, gamma, p, half)),
           0.5 * (half_inertia(theta, gamma + HALF_PI, p, half)
                  - half_inertia(theta, gamma - HALF_PI, p, half)))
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
    rows = (THETA[half], DTHETA[half], DGAMMA[half])  # theta, omega, nu of this half
    cols = (THETA[half], GAMMA[half], DTHETA[half], DGAMMA[half])  # theta, gamma, omega, nu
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
    th = THETA[half]
    rate = f_minus[th]  # dg/dy f- with g = theta_half - (phi + alpha0)
    if final:
        P = np.eye(NV)
        for i in range(NV):
            P[i, th] -= f_minus[i] / rate
        return dR @ P
    f_plus = _flow(t, y_plus, p_plus)
    jump = f_plus - dR @ f_minus
    S = dR.copy()
    for i in range(NV):
        S[i, th] += jump[i] / rate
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
    th = THETA[half]
    P = np.eye(NV)
    for i in range(NV):
        P[i, th] -= f[i] / f[th]
    return P


# ---- the map -----------------------------------------------------------------------------------


@njit(cache=True)
def flow_map(p_model, feet0, y0, with_jacobian, n_front, t_end, options, stop_on_lift_off,
             ext_angle, max_events):
    """n_front iterates of the return map from (y0, feet0) at t = 0, with the section border rule.

    ``options`` is an ``integrator.Options``. Returns a :class:`MapResult`: ``cause`` is
    FRONT_STEPS (``layout.EndCause``) on success, NO_REAR_TOUCHDOWN where the border rule's rear
    touchdown did not come, else as in ``run.simulate_kernel``. ``Phi`` is dy_final/dy0
    (NV x NV) when ``with_jacobian``, else the identity. ``n_unlocated`` counts cable switches
    left unlocated (chattering cables, whose guard is switched off): Phi misses their
    saltation. ``extended`` is True when the border rule applied.
    """
    p = _new_run_state(p_model, feet0, 0.0)
    n_y = N_AUG if with_jacobian else NY
    Y = np.zeros(n_y)
    for j in range(NY):
        Y[j] = y0[j]
    if with_jacobian:
        for j in range(NV):
            Y[NY + j * NV + j] = 1.0
    # No work integrated here (the power guards stay off), and the cables' regimes stay free.
    rules = Rules(stop_on_lift_off, False, False, options.chatter_s)
    loop = new_loop(p, max_events, rules)
    guards(0.0, Y, p, loop.g)
    for i in range(N_GUARDS):
        loop.watch.g_min[i] = loop.g[i]
    fate = Fate(WALKING, EndCause.T_END.value, np.nan, NO_HALF)
    fate, counts, t, n_steps, n_rhs = _iterate(p, Y, with_jacobian, n_front, t_end, options,
                                                loop, fate, rules)
    extended = False
    if fate.outcome == WALKING and fate.cause == EndCause.FRONT_STEPS:
        n_rear = 0
        n_front_ev = 0
        for i in range(counts.n_events):
            if loop.events[i, EV_DIR] == FORWARD:
                if loop.events[i, EV_WHEEL] == REAR:
                    n_rear += 1
                else:
                    n_front_ev += 1
        if n_rear == n_front_ev - 1 and Y[DTH_R] > 0.0 and ext_angle > 0.0:
            cause, t, extended, n_events = _border_rule(Y, p, t, with_jacobian, options,
                                                        ext_angle, loop, counts.n_events)
            fate = Fate(fate.outcome, cause, fate.lift_off_t, fate.lift_off_wheel)
            counts = Counts(n_events, counts.n_front_steps, counts.n_unlocated)
    Phi = np.eye(NV)
    if with_jacobian:
        for i in range(NV):
            for j in range(NV):
                Phi[i, j] = Y[NY + i * NV + j]
    return MapResult(fate.outcome, fate.cause, t, Y[:NY].copy(), _feet(p), loop.events,
                     counts.n_events, Phi, loop.watch.g_min, counts.n_unlocated, extended,
                     n_steps, n_rhs)


@njit(cache=True)
def _iterate(p, Y, with_jacobian, n_front, t_end, options, loop, fate, rules):
    """The map's hybrid loop from t = 0 until n_front front forward touchdowns (or the run's
    end), the saltation matrices applied at each event; returns (fate, counts, t, n_steps,
    n_rhs)."""
    system = System(aug_rhs, guards, guard, stage_alarm)
    no_samples = Samples(np.empty(0), np.empty((0, Y.shape[0])), 0)
    counts = Counts(0, 0, 0)
    t = 0.0
    h = 0.0
    n_steps = 0
    n_rhs = 0
    y_event = np.empty(NY)
    data_event = np.empty(p.data.shape[0])
    while True:
        if fate.lift_off_wheel >= 0:
            loop.watch.active[G_LIFT_R] = False
            loop.watch.active[G_LIFT_F] = False
        seg = integrate_to_event(system, p, loop.watch, options, t, Y, t_end, h, no_samples,
                                 options.max_steps - n_steps)
        t = seg.t
        h = seg.h
        n_steps += seg.n_steps
        n_rhs += seg.n_rhs
        if with_jacobian:  # the state at the event, before any reset: the switches' saltation
            y_event[:] = Y[:NY]
            data_event[:] = p.data
        n_front_before = counts.n_front_steps
        ev = handle_event(seg.code, t, Y, p, loop, fate, counts, rules)
        fate = ev.fate
        counts = ev.counts
        if with_jacobian and ev.switched:
            _saltations(t, Y, Packed(p.model, data_event), y_event, loop, ev.n_resets,
                        n_front_before, n_front)
        if ev.ended:
            break
        if counts.n_front_steps >= n_front:
            fate = Fate(fate.outcome, EndCause.FRONT_STEPS.value, fate.lift_off_t, fate.lift_off_wheel)
            break
    return fate, counts, t, n_steps, n_rhs


@njit(cache=True)
def _saltations(t, Y, p_event, y_event, loop, n_resets, n_front_steps, n_front):
    """Phi <- S Phi for an event's saltation matrices, in the order the event applied them: each
    tension-only cable turning taut or slack there (its slack guard fired; at the event's state),
    then each touchdown (``loop.resets``; the last front one of the map projects onto the
    section). ``n_front_steps`` counts the front forward touchdowns before this event."""
    for j in range(G_SLACK, G_CLIP):
        if loop.watch.fired[j]:
            _apply(cable_saltation(t, y_event, p_event, j - G_SLACK), Y)
    resets = loop.resets
    for r in range(n_resets):
        half = resets.half[r]
        step = resets.step[r]
        final = False
        if step == FORWARD and half == FRONT:
            final = n_front_steps + 1 >= n_front
            n_front_steps += 1
        S = touchdown_saltation(t, resets.y_before[r], resets.y_after[r],
                                Packed(p_event.model, resets.data_before[r]),
                                Packed(p_event.model, resets.data_after[r]), half, step, final)
        _apply(S, Y)


@njit(cache=True)
def _border_rule(Y, p, t, with_jacobian, options, ext_angle, loop, n_events):
    """After the final front touchdown: wait at most ext_angle / dtheta_r for the rear's, apply it
    and flow back to the section. Returns (cause, t, extended, n_events)."""
    no_samples = Samples(np.empty(0), np.empty((0, Y.shape[0])), 0)
    t_front = t
    active = np.zeros(N_GUARDS, dtype=np.bool_)
    active[G_TOUCH_R] = True
    watch = Watch(loop.watch.direction, active, loop.watch.g_min, loop.watch.fired)
    seg = integrate_to_event(System(aug_rhs, guards, guard, stage_alarm), p, watch, options, t, Y,
                             t + ext_angle / Y[DTH_R], 0.0, no_samples, BORDER_MAX_STEPS)
    t = seg.t
    if seg.code == hybrid.INTERRUPTED:
        return EndCause.INTERRUPTED.value, t, False, n_events
    if seg.code != hybrid.EVENT or not watch.fired[G_TOUCH_R]:
        return EndCause.NO_REAR_TOUCHDOWN.value, t_front, False, n_events
    y_minus = Y[:NY].copy()
    p_minus = Packed(p.model, p.data.copy())
    impact_reset(Y, p, REAR, FORWARD, loop.events[n_events])
    loop.events[n_events, EV_T] = t
    n_events += 1
    _mark_step(p, REAR, t)
    if with_jacobian:
        _apply(touchdown_saltation(t, y_minus, Y, p_minus, p, REAR, FORWARD, False), Y)
    # Backwards (in s = -t) to theta_f = phi - pi/N, watching only that guard (falling).
    active[G_TOUCH_R] = False
    active[G_BACK_F] = True
    back = loop.watch.direction.copy()
    back[G_BACK_F] = hybrid.FALLING
    seg = integrate_to_event(System(aug_rhs_backward, guards, guard, stage_alarm), p,
                             Watch(back, active, loop.watch.g_min, loop.watch.fired), options,
                             -t, Y, -t_front + (t - t_front), 0.0, no_samples, BORDER_MAX_STEPS)
    if seg.code == hybrid.INTERRUPTED:
        return EndCause.INTERRUPTED.value, t, False, n_events
    if seg.code != hybrid.EVENT:
        return EndCause.NO_REAR_TOUCHDOWN.value, t_front, False, n_events
    if with_jacobian:
        _apply(section_projection(-seg.t, Y[:NY], p, FRONT), Y)
    return EndCause.FRONT_STEPS.value, -seg.t, True, n_events
