"""Guards (witness functions: signed distances the integrator watches) and the judge of a run's fate."""

import numpy as np
from numba import njit

from .integrator import EITHER, LOCKED
from .layout import (
    CABLE_TENSION_ONLY,
    COLLAPSED,
    D_FEET,
    D_LAST_STEP,
    D_REGIME,
    DIVERGED,
    FELL,
    FRONT,
    G_BACK_F,
    G_BACK_R,
    G_CLIP,
    G_COLLAPSE,
    G_FALL_R,
    G_HINGE_TORQUE,
    G_HINGE_TURN,
    G_LIFT_F,
    G_LIFT_R,
    G_RAMP,
    G_RUNAWAY,
    G_SLACK,
    G_SLOW_F,
    G_SLOW_R,
    G_STALL_F,
    G_STALL_R,
    G_STROKE_TURN,
    G_TOUCH_F,
    G_TOUCH_R,
    HINGE,
    LIFTED_OFF,
    N_GUARDS,
    P_A,
    P_ALPHA0,
    P_C,
    P_CABLE,
    P_K,
    P_L,
    P_PHI,
    P_R,
    P_RATE_MAX,
    P_SLOW_TIME,
    P_STALL_TIME,
    P_T_RAMP,
    P_WORK_INDEX,
    REAR,
    REGIME_CLIPPED,
    REGIME_FREE,
    REGIME_SLACK,
    REGIME_TAUT,
    STALLED,
    WALKING,
)
from .walker import actuators, cable_guards, ground_reaction, mechanics_driven, point


@njit(cache=True)
def crossing(y, p):
    """Where the rods cross: (D, D * s_r, D * s_f) with D = sin(gamma_r - gamma_f).

    s_r, s_f are the distances from each hub to the intersection of the two rod lines; the
    products with D stay smooth when the rods turn parallel (D -> 0).
    """
    R = p.model[P_R]
    hrx = p.data[D_FEET + 0] + R * np.sin(y[0])
    hrz = p.data[D_FEET + 1] + R * np.cos(y[0])
    hfx = p.data[D_FEET + 2] + R * np.sin(y[2])
    hfz = p.data[D_FEET + 3] + R * np.cos(y[2])
    dx = hfx - hrx
    dz = hfz - hrz
    sr, cr = np.sin(y[1]), np.cos(y[1])
    sf, cf = np.sin(y[3]), np.cos(y[3])
    D = sr * cf - cr * sf
    return D, dx * cf - dz * sf, dx * cr - dz * sr


@njit(cache=True)
def guards(t, y, p, g):
    phi = p.model[P_PHI]
    alpha0 = p.model[P_ALPHA0]
    g[G_TOUCH_R] = y[0] - (phi + alpha0)
    g[G_TOUCH_F] = y[2] - (phi + alpha0)
    g[G_BACK_R] = y[0] - (phi - alpha0)
    g[G_BACK_F] = y[2] - (phi - alpha0)
    sp = np.sin(phi)
    cp = np.cos(phi)
    L = p.model[P_L]
    for h in range(2):
        x, z, vx, vz = point(y, p, h, L)
        g[G_FALL_R + h] = x * sp + z * cp
    D, Dsr, Dsf = crossing(y, p)
    a = p.model[P_A]
    g[G_COLLAPSE + 0] = Dsr - a * D
    g[G_COLLAPSE + 1] = L * D - Dsr
    g[G_COLLAPSE + 2] = Dsf - a * D
    g[G_COLLAPSE + 3] = L * D - Dsf
    u, du, tau = actuators(t, y, p)
    acc, tension, force_r, force_f, power, stretch, rate = mechanics_driven(y, p, u, du, tau)
    g[G_LIFT_R] = ground_reaction(y, p, REAR, acc, force_r)[0]
    g[G_LIFT_F] = ground_reaction(y, p, FRONT, acc, force_f)[0]
    fastest = 0.0
    for j in range(4, 8):
        fastest = max(fastest, abs(y[j]))
    g[G_RUNAWAY] = p.model[P_RATE_MAX] - fastest
    g[G_STALL_R] = p.data[D_LAST_STEP + 0] + p.model[P_STALL_TIME] - t
    g[G_STALL_F] = p.data[D_LAST_STEP + 1] + p.model[P_STALL_TIME] - t
    g[G_SLOW_R] = p.data[D_LAST_STEP + 0] + p.model[P_SLOW_TIME] - t
    g[G_SLOW_F] = p.data[D_LAST_STEP + 1] + p.model[P_SLOW_TIME] - t
    g[G_RAMP] = p.model[P_T_RAMP] - t
    for j in range(4):
        g[G_SLACK + j], g[G_CLIP + j] = cable_guards(stretch[j], rate[j], p, j)
        g[G_STROKE_TURN + j] = du[j]
    for h in range(2):
        g[G_HINGE_TORQUE + h] = tau[h]
        g[G_HINGE_TURN + h] = y[5 + 2 * h] - y[4 + 2 * h]


@njit(cache=True)
def watch_switches(active, p, work):
    """Switch on the guards of the switches that exist in this model: the slack/taut and clip
    switches of tension-only cables and, for a run that integrates the actuator work (``work``),
    the zeros of each driven cable's force (G_CLIP, also for linear cables) and stroke rate
    (G_STROKE_TURN), and of each driven hinge's torque (G_HINGE_TORQUE) and relative rate
    (G_HINGE_TURN), where its power changes sign (layout, D_WORK_*), and the end of the ramp-in
    (G_RAMP)."""
    tension_only = p.model[P_CABLE] == CABLE_TENSION_ONLY
    for j in range(4):
        turns = work and p.model[P_WORK_INDEX + j] >= 0.0
        active[G_SLACK + j] = tension_only
        active[G_CLIP + j] = tension_only or turns
        active[G_STROKE_TURN + j] = turns
    for h in range(2):
        turns = work and p.model[P_WORK_INDEX + HINGE + h] >= 0.0
        active[G_HINGE_TORQUE + h] = turns
        active[G_HINGE_TURN + h] = turns
    active[G_RAMP] = work and p.model[P_T_RAMP] > 0.0


@njit(cache=True)
def guard(k, t, y, p):
    """Guard k alone: the number ``guards`` writes to g[k], computed from no more than it needs
    (the integrator's root search calls it; the actuator guards, located most often in driven
    runs, need only the controller, the cable guards no ground reaction)."""
    if G_STROKE_TURN <= k < G_STROKE_TURN + 4:
        return actuators(t, y, p)[1][k - G_STROKE_TURN]
    if G_HINGE_TORQUE <= k < G_HINGE_TORQUE + 2:
        return actuators(t, y, p)[2][k - G_HINGE_TORQUE]
    if G_HINGE_TURN <= k < G_HINGE_TURN + 2:
        h = k - G_HINGE_TURN
        return y[5 + 2 * h] - y[4 + 2 * h]
    if G_SLACK <= k < G_STROKE_TURN:
        u, du, tau = actuators(t, y, p)
        stretch, rate = mechanics_driven(y, p, u, du, tau)[5:]
        j = (k - G_SLACK) % 4
        slack, clip = cable_guards(stretch[j], rate[j], p, j)
        return slack if k < G_CLIP else clip
    g = np.empty(N_GUARDS)
    guards(t, y, p, g)
    return g[k]


@njit(cache=True)
def _regime(prev, s, force):
    """The regime of a tension-only cable at stretch ``s`` and linear force ``force`` = k s + c
    ds/dt, coming from ``prev`` (REGIME_FREE: none, classify). A value exactly 0 leaves the
    regime it was reached from: the guard that fired has crossed to it."""
    slack = s < 0.0 if prev == REGIME_SLACK else s <= 0.0
    if slack:
        return REGIME_SLACK
    clipped = force <= 0.0 if prev == REGIME_TAUT or prev == REGIME_FREE else force < 0.0
    return REGIME_CLIPPED if clipped else REGIME_TAUT


@njit(cache=True)
def relock(t, y, p, direction, fresh):
    """Lock each tension-only cable's regime at (t, y) (layout.D_REGIME): ``fresh`` (the start, a
    reset) classifies every cable from its state; otherwise (any other event) each locked cable
    moves to the regime it has crossed into, and a free (chattering) cable stays free. The cables'
    guards are then watched as LOCKED."""
    if p.model[P_CABLE] != CABLE_TENSION_ONLY:
        return
    u, du, tau = actuators(t, y, p)
    stretch, rate = mechanics_driven(y, p, u, du, tau)[5:]
    for j in range(4):
        prev = p.data[D_REGIME + j]
        if prev == REGIME_FREE and not fresh:
            continue
        force = p.model[P_K] * stretch[j] + p.model[P_C] * rate[j]
        p.data[D_REGIME + j] = _regime(REGIME_FREE if fresh else prev, stretch[j], force)
        direction[G_SLACK + j] = LOCKED
        direction[G_CLIP + j] = LOCKED


@njit(cache=True)
def free_cable(p, direction, j):
    """Let cable j's force law follow its state again (REGIME_FREE: its switches chatter, and its
    guards are off until the next reset), its guards raw and watched either way."""
    p.data[D_REGIME + j] = REGIME_FREE
    direction[G_SLACK + j] = EITHER
    direction[G_CLIP + j] = EITHER


@njit(cache=True)
def _violated(g):
    """Guards already on their far side: terminal ones at or below 0, normal forces below 0."""
    out = g <= 0.0
    out[G_LIFT_R] = g[G_LIFT_R] < 0.0
    out[G_LIFT_F] = g[G_LIFT_F] < 0.0
    return out


@njit(cache=True)
def judge(crossed, t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off):
    """The run's fate from the guards in ``crossed``, in priority order: fall and collapse,
    runaway, lift-off (recorded once; terminal only on request), stall, then a step too slow
    (the mean speed of the step under way below stall_speed). Touchdowns are not here:
    they are resets. Returns (outcome, cause, lift_off_t, lift_off_wheel)."""
    for i in range(G_FALL_R, G_COLLAPSE + 4):
        if crossed[i] and outcome == WALKING:
            outcome = FELL if i < G_COLLAPSE else COLLAPSED
            cause = i
    if crossed[G_RUNAWAY] and outcome == WALKING:
        outcome = DIVERGED
        cause = G_RUNAWAY
    for h in range(2):
        if crossed[G_LIFT_R + h] and lift_off_wheel < 0:
            lift_off_t = t
            lift_off_wheel = h
            if stop_on_lift_off and outcome == WALKING:
                outcome = LIFTED_OFF
                cause = G_LIFT_R + h
    for h in range(2):
        if crossed[G_STALL_R + h] and outcome == WALKING:
            outcome = STALLED
            cause = G_STALL_R + h
    for h in range(2):
        if crossed[G_SLOW_R + h] and outcome == WALKING:
            outcome = STALLED
            cause = G_SLOW_R + h
    return outcome, cause, lift_off_t, lift_off_wheel


@njit(cache=True)
def judge_touchdown(y, p, half, step, gi, t, outcome, cause, n_front_steps):
    """The fate after ``half``'s reset (``step`` +1 forward, -1 backward; ``gi`` its guard): a
    forward step restarts that wheel's stall clock, and a new stance leg that already rolls back
    is a backward touchdown now (its guard cannot see a crossing from 0); a backward touchdown is
    a stall. Returns (outcome, cause, n_front_steps)."""
    if step == 1:
        p.data[D_LAST_STEP + half] = t
        if half == FRONT:
            n_front_steps += 1
        if y[4 + 2 * half] <= 0.0 and outcome == WALKING:
            outcome = STALLED
            cause = G_BACK_R + half
    elif outcome == WALKING:
        outcome = STALLED
        cause = gi
    return outcome, cause, n_front_steps


@njit(cache=True)
def judge_new_stance(t, y, p, g, g_min, outcome, cause, lift_off_t, lift_off_wheel,
                     stop_on_lift_off):
    """After resets: a new stance can start with a negative normal force, which no crossing will
    show; judge the normal forces at the new state (``g`` is scratch, ``g_min`` updated). Returns
    (outcome, cause, lift_off_t, lift_off_wheel) as :func:`judge`."""
    guards(t, y, p, g)
    g_min[G_LIFT_R] = min(g_min[G_LIFT_R], g[G_LIFT_R])
    g_min[G_LIFT_F] = min(g_min[G_LIFT_F], g[G_LIFT_F])
    lifted = np.zeros(g.shape[0], dtype=np.bool_)
    lifted[G_LIFT_R] = g[G_LIFT_R] < 0.0
    lifted[G_LIFT_F] = g[G_LIFT_F] < 0.0
    return judge(lifted, t, outcome, cause, lift_off_t, lift_off_wheel, stop_on_lift_off)
