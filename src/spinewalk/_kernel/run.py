"""The hybrid run loop (integrate, reset at touchdowns, judge) and the observables of a run."""

import numpy as np
from numba import njit

from . import integrator as hybrid
from .impact import impact_reset
from .integrator import integrate_to_event
from .layout import (
    CAUSE_EVENTS_FULL,
    CAUSE_FRONT_STEPS,
    CAUSE_INTERRUPTED,
    CAUSE_SOLVER,
    CAUSE_T_END,
    CHATTER_S,
    D_FEET,
    D_LAST_STEP,
    D_REGIME,
    DIVERGED,
    EV_COLS,
    EV_T,
    G_BACK_R,
    G_LIFT_F,
    G_LIFT_R,
    G_SLACK,
    G_STROKE_TURN,
    G_TOUCH_R,
    GUARD_DIRECTION,
    N_GUARDS,
    N_OBS,
    OBS_ELASTIC,
    OBS_GRAVITY,
    OBS_HINGE_POWER,
    OBS_HUB,
    OBS_KINETIC,
    OBS_NORMAL,
    OBS_POWER,
    OBS_STROKE,
    OBS_STROKE_RATE,
    OBS_TANGENTIAL,
    OBS_TENSION,
    OBS_TORQUE,
    P_R,
    REGIME_FREE,
    WALKING,
    Y_DAMP,
    Packed,
)
from .walker import (
    actuators,
    carries_work,
    close_work,
    energy,
    ground_reaction,
    hinge_power,
    mechanics_driven,
    positive_work,
    rhs,
    stage_alarm,
)
from .witness import (
    _violated,
    free_cable,
    guard,
    guards,
    judge,
    judge_new_stance,
    judge_touchdown,
    relock,
    watch_switches,
)


@njit(cache=True)
def simulate_kernel(p_in, y0, t0, t_end, rtol, atol, h_max, t_tol, simultaneous_s, out_times,
                    stop_on_lift_off, max_events, max_steps, stop_after_front_steps=0):
    """The hybrid run: integrate, and at each guard crossing apply the walker's reset or end the run.

    ``p_in`` is a ``Packed(model, data)``: the model is only read, the run works on a copy of the
    data (the start's feet; the last-step times are set to t0 here).

    Returns (outcome, cause, t_final, y_final, data_final, events, n_events, out_y, out_feet,
    out_work, out_k, g_min, lift_off_t, lift_off_wheel, n_steps, n_rhs); ``out_work`` is the
    positive actuator work W+ at each sample (0 without the work quadratures). ``cause`` is the index of the guard that
    ended the run, or one of the negative ``layout.CAUSE_*`` codes: it reached t_end, the solver
    failed, the event buffer is full, it stopped after ``stop_after_front_steps`` > 0 front forward
    touchdowns (right after the last one's reset), or SIGINT arrived (``CAUSE_INTERRUPTED``: the
    outcome is then meaningless and the caller raises ``KeyboardInterrupt``).
    """
    p = Packed(p_in.model, p_in.data.copy())
    y = y0.copy()
    p.data[D_LAST_STEP] = t0
    p.data[D_LAST_STEP + 1] = t0
    events = np.empty((max_events, EV_COLS))
    n_out = out_times.shape[0]
    out_y = np.empty((n_out, y.shape[0]))  # NY, or more with the actuators' work
    out_feet = np.empty((n_out, 4))
    out_work = np.zeros(n_out)
    direction = GUARD_DIRECTION.copy()
    active = np.ones(N_GUARDS, dtype=np.bool_)
    driven = carries_work(y)  # the positive work is integrated: watch its kinks
    watch_switches(active, p, driven)
    relock(t0, y, p, direction, True)
    last_switch = np.full(N_GUARDS, -np.inf)
    fired = np.zeros(N_GUARDS, dtype=np.bool_)
    g_min = np.full(N_GUARDS, np.inf)
    g = np.empty(N_GUARDS)
    # A driven run's quadratures (E_damp, each W_j) restart from 0 in every stretch, so that the
    # step control holds each stretch's integral to rtol, not the run's total so far (its
    # actuators may pump many times E(0) through the cables). A passive run keeps its quadrature
    # whole: its steps, and so its numbers, stay those of earlier versions.
    first = Y_DAMP if driven else y.shape[0]
    base = np.zeros(y.shape[0])
    lift_off_t = np.nan
    lift_off_wheel = -1
    n_events = 0
    out_k = 0
    n_steps = 0
    n_rhs = 0
    t = t0
    h = 0.0
    outcome = WALKING
    cause = CAUSE_T_END
    n_front_steps = 0

    # A start that already breaks a terminal condition ends at once.
    guards(t, y, p, g)
    for i in range(N_GUARDS):
        g_min[i] = g[i]
    outcome, cause, lift_off_t, lift_off_wheel = judge(
        _violated(g), t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
    if outcome != WALKING:
        return (outcome, cause, t, y, p.data, events, n_events, out_y, out_feet, out_work, out_k,
                g_min, lift_off_t, lift_off_wheel, n_steps, n_rhs)

    while True:
        k_before = out_k
        if lift_off_wheel >= 0:  # only the first lift-off is reported
            active[G_LIFT_R] = False
            active[G_LIFT_F] = False
        for j in range(first, y.shape[0]):
            base[j] = y[j]
            y[j] = 0.0
        code, t, h, out_k, ns, nr = integrate_to_event(
            rhs, guards, guard, stage_alarm, direction, active, t, y, t_end, h, p, rtol, atol, h_max, t_tol,
            simultaneous_s, out_times, out_y, out_k, g_min, fired, max_steps - n_steps)
        n_steps += ns
        n_rhs += nr
        for j in range(first, y.shape[0]):
            y[j] += base[j]
        for k in range(k_before, out_k):
            for j in range(first, y.shape[0]):
                out_y[k, j] += base[j]
            for j in range(4):
                out_feet[k, j] = p.data[D_FEET + j]
            if driven:  # the samples lie in this stretch: its W_j bases hold for them
                out_work[k] = positive_work(out_y[k], p)
        if code == hybrid.REACHED_END:
            break
        if code == hybrid.INTERRUPTED:
            cause = CAUSE_INTERRUPTED
            break
        finite = True
        for j in range(y.shape[0]):
            if not np.isfinite(y[j]):
                finite = False
        if code != hybrid.EVENT or not finite:
            outcome = DIVERGED
            cause = CAUSE_SOLVER
            break
        close_work(y, p)  # every event ends a stretch in which no actuator power changed sign
        # Terminal guards first: a fall or collapse ends the run before any reset.
        outcome, cause, lift_off_t, lift_off_wheel = judge(
            fired, t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
        if outcome != WALKING:
            break
        for j in range(G_SLACK, N_GUARDS):
            if fired[j]:
                if t - last_switch[j] < CHATTER_S:
                    active[j] = False
                    if j < G_STROKE_TURN:  # a cable's switch: its force law follows its state
                        free_cable(p, direction, (j - G_SLACK) % 4)
                last_switch[j] = t
        relock(t, y, p, direction, False)
        # Touchdowns: each wheel takes its own impulse; simultaneous ones both happen.
        reset = False
        for h_ in range(2):
            for step in (1, -1):
                gi = (G_TOUCH_R if step == 1 else G_BACK_R) + h_
                if not fired[gi]:
                    continue
                if n_events >= max_events:
                    outcome = DIVERGED
                    cause = CAUSE_EVENTS_FULL
                    break
                impact_reset(y, p, h_, step, events[n_events])
                watch_switches(active, p, driven)
                events[n_events, EV_T] = t
                n_events += 1
                reset = True
                outcome, cause, n_front_steps = judge_touchdown(
                    y, p, h_, step, gi, t, outcome, cause, n_front_steps)
        if outcome != WALKING:
            break
        if reset:
            relock(t, y, p, direction, True)
            outcome, cause, lift_off_t, lift_off_wheel = judge_new_stance(
                t, y, p, g, g_min, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
            if outcome != WALKING:
                break
        if stop_after_front_steps > 0 and n_front_steps >= stop_after_front_steps:
            cause = CAUSE_FRONT_STEPS
            break
    return (outcome, cause, t, y, p.data, events, n_events, out_y, out_feet, out_work, out_k,
            g_min, lift_off_t, lift_off_wheel, n_steps, n_rhs)


@njit(cache=True)
def observe(ts, ys, feet, p_in):
    """Observables at each sample (time ``ts[i]``, state ``ys[i]``), columns ``layout.OBS_*``:
    tensions (4), normal (2) and tangential (2) ground forces, hubs (4), energies (3), actuator
    strokes (4), stroke rates (4) and powers P_j = -F_j du_j/dt (4), hinge torques (2) and hinge
    powers tau_i (dgamma_i/dt - dtheta_i/dt) (2).

    ``p_in`` is a Packed; each sample's feet replace its data's (on a copy)."""
    n = ys.shape[0]
    out = np.empty((n, N_OBS))
    p = Packed(p_in.model, p_in.data.copy())
    for j in range(4):  # each sample's cables follow its state (it lies inside a regime's stretch)
        p.data[D_REGIME + j] = REGIME_FREE
    for i in range(n):
        y = ys[i]
        for j in range(4):
            p.data[D_FEET + j] = feet[i, j]
        u, du, tau = actuators(ts[i], y, p)
        acc, tension, force_r, force_f, power, stretch, rate = mechanics_driven(y, p, u, du, tau)
        for j in range(4):
            out[i, OBS_TENSION + j] = tension[j]
            out[i, OBS_STROKE + j] = u[j]
            out[i, OBS_STROKE_RATE + j] = du[j]
            out[i, OBS_POWER + j] = -tension[j] * du[j]
        for h in range(2):
            out[i, OBS_TORQUE + h] = tau[h]
            out[i, OBS_HINGE_POWER + h] = hinge_power(y, tau, h)
            normal, tangential = ground_reaction(y, p, h, acc, force_r if h == 0 else force_f)
            out[i, OBS_NORMAL + h] = normal
            out[i, OBS_TANGENTIAL + h] = tangential
            out[i, OBS_HUB + 2 * h] = p.data[D_FEET + 2 * h] + p.model[P_R] * np.sin(y[2 * h])
            out[i, OBS_HUB + 2 * h + 1] = p.data[D_FEET + 2 * h + 1] + p.model[P_R] * np.cos(y[2 * h])
        kinetic, gravity, elastic = energy(ts[i], y, p)
        out[i, OBS_KINETIC] = kinetic
        out[i, OBS_GRAVITY] = gravity
        out[i, OBS_ELASTIC] = elastic
    return out
