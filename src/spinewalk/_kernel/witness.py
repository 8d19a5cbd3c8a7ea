"""Guards (witness functions: signed distances the integrator watches) and the judge of a run's fate.

The guards come in the groups of ``layout.GUARD_TABLE``, each computed by the function the table
names (:func:`touchdown_guards` ...) from (t, y, p) and the :class:`GuardInputs` they share;
:func:`guards` evaluates them all, :func:`guard` one (for the root search). The judges turn the
guards that fired into the run's :class:`Fate`.
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from .directions import EITHER, LOCKED
from .ground import height_above
from .layout import (
    CABLE_TENSION_ONLY,
    COLLAPSED,
    D_FOOT_X,
    D_FOOT_Z,
    D_LAST_STEP,
    D_NEXT,
    D_OFFSET,
    D_PREV,
    D_REGIME,
    DGA_F,
    DGA_R,
    DIVERGED,
    DTH_F,
    DTH_R,
    DTHETA,
    FELL,
    FORWARD,
    FRONT,
    G_BACK,
    G_CLIP,
    G_COLLAPSE,
    G_FALL,
    G_HINGE_TORQUE,
    G_HINGE_TURN,
    G_LIFT,
    G_LIFT_F,
    G_LIFT_R,
    G_RAMP,
    G_RUNAWAY,
    G_SLACK,
    G_SLOW,
    G_STALL,
    G_STROKE_TURN,
    G_TERRAIN_END,
    G_TOUCH,
    GA_F,
    GA_R,
    GUARD_GROUP_END,
    GUARD_GROUP_FIRST,
    GUARD_LOCATE,
    GUARD_TABLE,
    HINGE,
    LIFTED_OFF,
    LOCATE_ACTUATORS,
    LOCATE_ALL,
    LOCATE_MECHANICS,
    LOCATE_STATE,
    N_CABLES,
    N_COLLAPSE,
    N_GUARDS,
    N_HALVES,
    N_Q,
    P_A,
    P_ALPHA0,
    P_CABLE,
    P_CABLE_C,
    P_CABLE_K,
    P_CABLE_LAW,
    P_GROUND_END,
    P_L,
    P_PHI,
    P_R,
    P_RATE_MAX,
    P_SLOW_TIME,
    P_STALL_TIME,
    P_T_RAMP,
    P_TERRAIN,
    P_WORK_INDEX,
    RATE,
    REAR,
    REGIME_CLIPPED,
    REGIME_FREE,
    REGIME_SLACK,
    REGIME_TAUT,
    STALLED,
    TERRAIN_SLOPE,
    TH_F,
    TH_R,
    THETA,
    WALKING,
)
from .walker import actuators, cable_guards, ground_reaction, mechanics_driven, point


class Fate(NamedTuple):
    """A run's fate so far: its outcome (layout: WALKING ...), the cause (a guard's index, or an
    ``layout.EndCause`` value), and the first lift-off's time and wheel (NaN, NO_HALF: none)."""

    outcome: int
    cause: int
    lift_off_t: float
    lift_off_wheel: int


@njit(cache=True)
def crossing(y, p):
    """Where the rods cross: (D, D * s_r, D * s_f) with D = sin(gamma_r - gamma_f).

    s_r, s_f are the distances from each hub to the intersection of the two rod lines; the
    products with D stay smooth when the rods turn parallel (D -> 0).
    """
    R = p.model[P_R]
    hrx = p.data[D_FOOT_X[REAR]] + R * np.sin(y[TH_R])
    hrz = p.data[D_FOOT_Z[REAR]] + R * np.cos(y[TH_R])
    hfx = p.data[D_FOOT_X[FRONT]] + R * np.sin(y[TH_F])
    hfz = p.data[D_FOOT_Z[FRONT]] + R * np.cos(y[TH_F])
    dx = hfx - hrx
    dz = hfz - hrz
    sr, cr = np.sin(y[GA_R]), np.cos(y[GA_R])
    sf, cf = np.sin(y[GA_F]), np.cos(y[GA_F])
    D = sr * cf - cr * sf
    return D, dx * cf - dz * sf, dx * cr - dz * sr


# ---- the guards: one function per group of layout.GUARD_TABLE, in its order --------------------


class GuardInputs(NamedTuple):
    """What the guards read besides (t, y, p), computed once for all of them: the controller's
    strokes, rates and hinge torques, and the dynamics' accelerations, cable forces on each half
    and cable stretches and stretch rates. Where one guard is evaluated alone (:func:`guard`),
    what its group does not need is NaN."""

    u: tuple
    du: tuple
    tau: tuple
    acc: tuple
    force_r: tuple
    force_f: tuple
    stretch: tuple
    rate: tuple


@njit(cache=True, inline='always')
def guard_inputs(t, y, p, level):
    """The :class:`GuardInputs` at (t, y) that ``level`` (layout.LOCATE_*) needs: none for
    LOCATE_STATE, the actuators' for LOCATE_ACTUATORS, all of them else (the dynamics then raise
    the run state's alarm where a locked cable law fails, as a step's stages do)."""
    nan4 = (np.nan, np.nan, np.nan, np.nan)
    nan2 = (np.nan, np.nan)
    if level == LOCATE_STATE:
        return GuardInputs(nan4, nan4, nan2, nan4, nan2, nan2, nan4, nan4)
    u, du, tau = actuators(t, y, p)
    if level == LOCATE_ACTUATORS:
        return GuardInputs(u, du, tau, nan4, nan2, nan2, nan4, nan4)
    acc, tension, force_r, force_f, power, stretch, rate = mechanics_driven(t, y, p, u, du, tau)
    return GuardInputs(u, du, tau, acc, force_r, force_f, stretch, rate)


@njit(cache=True)
def _tip_height(y, p, half, shift, line):
    """Height above the ground (``ground.height_above``, on the step terrain the line ``line``)
    of the tip of wheel ``half``'s leg at angle theta - shift."""
    R = p.model[P_R]
    th = y[THETA[half]]
    hx = p.data[D_FOOT_X[half]] + R * np.sin(th)
    hz = p.data[D_FOOT_Z[half]] + R * np.cos(th)
    return height_above(p, half, hx - R * np.sin(th - shift), hz - R * np.cos(th - shift), line)


@njit(cache=True, inline='always')
def touchdown_guards(t, y, p, c):
    """Each half's forward touchdown, rising: on the plain slope theta - (phi + alpha0); on other
    ground how far the ground is above the next leg's tip (at theta - 2 alpha0)."""
    if p.model[P_TERRAIN] == TERRAIN_SLOPE:
        phi = p.model[P_PHI]
        alpha0 = p.model[P_ALPHA0]
        return y[TH_R] - (phi + alpha0), y[TH_F] - (phi + alpha0)
    shift = 2.0 * p.model[P_ALPHA0]
    return (-_tip_height(y, p, REAR, shift, D_NEXT), -_tip_height(y, p, FRONT, shift, D_NEXT))


@njit(cache=True, inline='always')
def backward_guards(t, y, p, c):
    """Each half's backward touchdown, falling: on the plain slope theta - (phi - alpha0); on
    other ground the height of the previous leg's tip (at theta + 2 alpha0) above the ground
    (the step terrain: its previous foot's line)."""
    if p.model[P_TERRAIN] == TERRAIN_SLOPE:
        phi = p.model[P_PHI]
        alpha0 = p.model[P_ALPHA0]
        return y[TH_R] - (phi - alpha0), y[TH_F] - (phi - alpha0)
    shift = -2.0 * p.model[P_ALPHA0]
    return _tip_height(y, p, REAR, shift, D_PREV), _tip_height(y, p, FRONT, shift, D_PREV)


@njit(cache=True, inline='always')
def fall_guards(t, y, p, c):
    """Height of each rod's top above the ground: the plain slope's distance x sin(phi) +
    z cos(phi), else the height above the ground (the step terrain: the wheel's stance line)."""
    L = p.model[P_L]
    xr, zr, _, _ = point(y, p, REAR, L)
    xf, zf, _, _ = point(y, p, FRONT, L)
    if p.model[P_TERRAIN] == TERRAIN_SLOPE:
        phi = p.model[P_PHI]
        sp = np.sin(phi)
        cp = np.cos(phi)
        return xr * sp + zr * cp, xf * sp + zf * cp
    return height_above(p, REAR, xr, zr, D_OFFSET), height_above(p, FRONT, xf, zf, D_OFFSET)


@njit(cache=True, inline='always')
def collapse_guards(t, y, p, c):
    """Where the rods cross against each rod's cable points, times D (:func:`crossing`): > 0 while
    the crossing lies between a and L on both rods (rear low, rear high, front low, front high)."""
    D, Dsr, Dsf = crossing(y, p)
    a = p.model[P_A]
    L = p.model[P_L]
    return Dsr - a * D, L * D - Dsr, Dsf - a * D, L * D - Dsf


@njit(cache=True, inline='always')
def lift_guards(t, y, p, c):
    """Each stance foot's normal force."""
    return (ground_reaction(y, p, REAR, c.acc, c.force_r)[0],
            ground_reaction(y, p, FRONT, c.acc, c.force_f)[0])


@njit(cache=True, inline='always')
def runaway_guard(t, y, p, c):
    """rate_max less the fastest angular rate."""
    fastest = 0.0
    for j in range(RATE, RATE + N_Q):
        fastest = max(fastest, abs(y[j]))
    return (p.model[P_RATE_MAX] - fastest,)


@njit(cache=True, inline='always')
def stall_guards(t, y, p, c):
    """Time left before each wheel has gone stall_time without a forward step."""
    return (p.data[D_LAST_STEP + REAR] + p.model[P_STALL_TIME] - t,
            p.data[D_LAST_STEP + FRONT] + p.model[P_STALL_TIME] - t)


@njit(cache=True, inline='always')
def slack_guards(t, y, p, c):
    """Each cable's slack/taut switch (:func:`walker.cable_guards`)."""
    return (cable_guards(c.stretch[0], c.rate[0], p, 0)[0],
            cable_guards(c.stretch[1], c.rate[1], p, 1)[0],
            cable_guards(c.stretch[2], c.rate[2], p, 2)[0],
            cable_guards(c.stretch[3], c.rate[3], p, 3)[0])


@njit(cache=True, inline='always')
def clip_guards(t, y, p, c):
    """Each cable's clip switch (:func:`walker.cable_guards`)."""
    return (cable_guards(c.stretch[0], c.rate[0], p, 0)[1],
            cable_guards(c.stretch[1], c.rate[1], p, 1)[1],
            cable_guards(c.stretch[2], c.rate[2], p, 2)[1],
            cable_guards(c.stretch[3], c.rate[3], p, 3)[1])


@njit(cache=True, inline='always')
def stroke_turn_guards(t, y, p, c):
    """Each cable actuator's stroke rate du_j/dt."""
    return c.du


@njit(cache=True, inline='always')
def hinge_torque_guards(t, y, p, c):
    """Each hinge's torque."""
    return c.tau


@njit(cache=True, inline='always')
def hinge_turn_guards(t, y, p, c):
    """Each rod's rate relative to its wheel, dgamma/dt - dtheta/dt."""
    return y[DGA_R] - y[DTH_R], y[DGA_F] - y[DTH_F]


@njit(cache=True, inline='always')
def slow_guards(t, y, p, c):
    """Time left before the mean speed of each wheel's step under way is below stall_speed."""
    return (p.data[D_LAST_STEP + REAR] + p.model[P_SLOW_TIME] - t,
            p.data[D_LAST_STEP + FRONT] + p.model[P_SLOW_TIME] - t)


@njit(cache=True, inline='always')
def ramp_guard(t, y, p, c):
    """Time left in the ramp-in."""
    return (p.model[P_T_RAMP] - t,)


@njit(cache=True, inline='always')
def terrain_end_guard(t, y, p, c):
    """Room left on the random terrain: P_GROUND_END less the farther hub's x."""
    R = p.model[P_R]
    xr = p.data[D_FOOT_X[REAR]] + R * np.sin(y[TH_R])
    xf = p.data[D_FOOT_X[FRONT]] + R * np.sin(y[TH_F])
    return (p.model[P_GROUND_END] - max(xr, xf),)


@njit(cache=True, inline='always')
def _put(g, first, values):
    """A group's values into g from its first index on."""
    for m in range(len(values)):
        g[first + m] = values[m]


@njit(cache=True, inline='always')
def _evaluate(t, y, p, c, g, lo, hi):
    """Write into g the guards of the groups whose first index lies in [lo, hi), each by the
    function that layout.GUARD_TABLE names for it, in the table's order."""
    if lo <= G_TOUCH < hi:
        _put(g, G_TOUCH, touchdown_guards(t, y, p, c))
    if lo <= G_BACK < hi:
        _put(g, G_BACK, backward_guards(t, y, p, c))
    if lo <= G_FALL < hi:
        _put(g, G_FALL, fall_guards(t, y, p, c))
    if lo <= G_COLLAPSE < hi:
        _put(g, G_COLLAPSE, collapse_guards(t, y, p, c))
    if lo <= G_LIFT < hi:
        _put(g, G_LIFT, lift_guards(t, y, p, c))
    if lo <= G_RUNAWAY < hi:
        _put(g, G_RUNAWAY, runaway_guard(t, y, p, c))
    if lo <= G_STALL < hi:
        _put(g, G_STALL, stall_guards(t, y, p, c))
    if lo <= G_SLACK < hi:
        _put(g, G_SLACK, slack_guards(t, y, p, c))
    if lo <= G_CLIP < hi:
        _put(g, G_CLIP, clip_guards(t, y, p, c))
    if lo <= G_STROKE_TURN < hi:
        _put(g, G_STROKE_TURN, stroke_turn_guards(t, y, p, c))
    if lo <= G_HINGE_TORQUE < hi:
        _put(g, G_HINGE_TORQUE, hinge_torque_guards(t, y, p, c))
    if lo <= G_HINGE_TURN < hi:
        _put(g, G_HINGE_TURN, hinge_turn_guards(t, y, p, c))
    if lo <= G_SLOW < hi:
        _put(g, G_SLOW, slow_guards(t, y, p, c))
    if lo <= G_RAMP < hi:
        _put(g, G_RAMP, ramp_guard(t, y, p, c))
    if lo <= G_TERRAIN_END < hi:
        _put(g, G_TERRAIN_END, terrain_end_guard(t, y, p, c))


# The functions the table names, in its order (a renamed or missing one fails here). Each writes
# where :func:`_evaluate` puts it: tests/test_walker_outcomes.py checks that against the table.
GUARD_FUNCTIONS = tuple(globals()[row.function] for row in GUARD_TABLE)


@njit(cache=True)
def guards(t, y, p, g):
    """Every guard at (t, y) into g, group by group (layout.GUARD_TABLE)."""
    _evaluate(t, y, p, guard_inputs(t, y, p, LOCATE_MECHANICS), g, 0, N_GUARDS)


@njit(cache=True)
def watch_switches(active, p, work):
    """Switch on the guards of the switches that exist in this model: the slack/taut and clip
    switches of tension-only cables and, for a run that integrates the actuator work (``work``),
    the zeros of each driven cable's force (G_CLIP, also for linear cables) and stroke rate
    (G_STROKE_TURN), and of each driven hinge's torque (G_HINGE_TORQUE) and relative rate
    (G_HINGE_TURN), where its power changes sign (layout, D_WORK_*), and the end of the ramp-in
    (G_RAMP)."""
    for j in range(N_CABLES):
        tension_only = p.model[P_CABLE_LAW + j] == CABLE_TENSION_ONLY
        turns = work and p.model[P_WORK_INDEX + j] >= 0.0
        active[G_SLACK + j] = tension_only
        active[G_CLIP + j] = tension_only or turns
        active[G_STROKE_TURN + j] = turns
    for half in range(N_HALVES):
        turns = work and p.model[P_WORK_INDEX + HINGE + half] >= 0.0
        active[G_HINGE_TORQUE + half] = turns
        active[G_HINGE_TURN + half] = turns
    active[G_RAMP] = work and p.model[P_T_RAMP] > 0.0
    active[G_TERRAIN_END] = p.model[P_GROUND_END] < np.inf


@njit(cache=True)
def guard(k, t, y, p, g):
    """Guard k alone: the number ``guards`` writes to g[k], computed as its group's ``locate``
    in layout.GUARD_TABLE says (the integrator's root search calls it; the actuator guards,
    located most often in driven runs, need only the controller, the cable guards no ground
    reaction; the others are evaluated with all guards). ``g`` is scratch of N_GUARDS."""
    level = GUARD_LOCATE[k]
    if level == LOCATE_ALL:
        guards(t, y, p, g)
    else:
        _evaluate(t, y, p, guard_inputs(t, y, p, level), g, GUARD_GROUP_FIRST[k], GUARD_GROUP_END[k])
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
    stretch, rate = mechanics_driven(t, y, p, u, du, tau)[5:]
    for j in range(N_CABLES):
        prev = p.data[D_REGIME + j]
        if p.model[P_CABLE_LAW + j] != CABLE_TENSION_ONLY or (prev == REGIME_FREE and not fresh):
            continue
        force = p.model[P_CABLE_K + j] * stretch[j] + p.model[P_CABLE_C + j] * rate[j]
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
def judge(crossed, t, fate, stop_on_lift_off):
    """The run's fate from the guards in ``crossed``, in priority order: fall and collapse,
    runaway, lift-off (recorded once; terminal only on request), stall, then a step too slow
    (the mean speed of the step under way below stall_speed), and the end of the random
    terrain's knots (the run stops walking, cause G_TERRAIN_END). Touchdowns are not here:
    they are resets. Returns the new :class:`Fate`."""
    outcome, cause, lift_off_t, lift_off_wheel = fate
    for half in range(N_HALVES):
        if crossed[G_FALL + half] and outcome == WALKING:
            outcome = FELL
            cause = G_FALL + half
    for m in range(N_COLLAPSE):
        if crossed[G_COLLAPSE + m] and outcome == WALKING:
            outcome = COLLAPSED
            cause = G_COLLAPSE + m
    if crossed[G_RUNAWAY] and outcome == WALKING:
        outcome = DIVERGED
        cause = G_RUNAWAY
    for half in range(N_HALVES):
        if crossed[G_LIFT + half] and lift_off_wheel < 0:
            lift_off_t = t
            lift_off_wheel = half
            if stop_on_lift_off and outcome == WALKING:
                outcome = LIFTED_OFF
                cause = G_LIFT + half
    for half in range(N_HALVES):
        if crossed[G_STALL + half] and outcome == WALKING:
            outcome = STALLED
            cause = G_STALL + half
    for half in range(N_HALVES):
        if crossed[G_SLOW + half] and outcome == WALKING:
            outcome = STALLED
            cause = G_SLOW + half
    if crossed[G_TERRAIN_END] and outcome == WALKING:  # no failure: the run stops, still walking
        cause = G_TERRAIN_END
    return Fate(outcome, cause, lift_off_t, lift_off_wheel)


@njit(cache=True)
def judge_touchdown(y, p, half, step, t, fate, n_front_steps):
    """The fate after ``half``'s reset (``step`` FORWARD or BACKWARD): a forward step restarts
    that wheel's stall clock, and a new stance leg that already rolls back is a backward
    touchdown now (its guard cannot see a crossing from 0); a backward touchdown is a stall.
    Returns (fate, n_front_steps)."""
    outcome, cause, lift_off_t, lift_off_wheel = fate
    if step == FORWARD:
        p.data[D_LAST_STEP + half] = t
        if half == FRONT:
            n_front_steps += 1
        if y[DTHETA[half]] <= 0.0 and outcome == WALKING:
            outcome = STALLED
            cause = G_BACK + half
    elif outcome == WALKING:
        outcome = STALLED
        cause = G_BACK + half
    return Fate(outcome, cause, lift_off_t, lift_off_wheel), n_front_steps


@njit(cache=True)
def judge_new_stance(t, y, p, g, g_min, fate, stop_on_lift_off):
    """After resets: a new stance can start with a negative normal force, which no crossing will
    show; judge the normal forces at the new state (``g`` is scratch, ``g_min`` updated). Returns
    the new :class:`Fate` as :func:`judge`."""
    guards(t, y, p, g)
    g_min[G_LIFT_R] = min(g_min[G_LIFT_R], g[G_LIFT_R])
    g_min[G_LIFT_F] = min(g_min[G_LIFT_F], g[G_LIFT_F])
    lifted = np.zeros(g.shape[0], dtype=np.bool_)
    lifted[G_LIFT_R] = g[G_LIFT_R] < 0.0
    lifted[G_LIFT_F] = g[G_LIFT_F] < 0.0
    return judge(lifted, t, fate, stop_on_lift_off)
