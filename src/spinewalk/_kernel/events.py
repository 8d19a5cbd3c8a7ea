"""What the walker does when the integrator stops: the one event routine of the hybrid loops.

The run (``run.simulate_kernel``) and the return map (``variational.flow_map``) both loop over
``integrator.integrate_to_event`` and hand what it returned to :func:`handle_event`, which turns
its code into the run's fate (the end of the span, Ctrl-C, a solver failure) and, at an event:

1. closes the actuators' work stretch (``walker.close_work``);
2. judges the terminal guards that fired: a fall or collapse ends the run before any reset;
3. keeps the switches' books: a guard firing again within ``chatter_s`` of its last firing is
   chattering and goes off until the next touchdown, a cable's force law then following its
   state (``witness.free_cable``);
4. re-locks the tension-only cables' regimes (``witness.relock``; the run only: the return map
   integrates the free law);
5. applies each fired touchdown's reset (``impact.impact_reset``), rear first, forward before
   backward (simultaneous touchdowns all happen: each wheel takes its own impulse), records it
   and judges it (``witness.judge_touchdown``);
6. after resets, judges the new stance (``witness.judge_new_stance``).

The return map's extras, its saltation matrices, need the states around each reset:
:class:`Resets` records them (the state before and after each reset, in the order applied), and
the map applies its matrices after the routine, in the same order. The loops' arrays that an
event changes are one :class:`Loop`; its scalars come back as :class:`Counts` and a
``witness.Fate``.
"""

from typing import NamedTuple

import numpy as np
from numba import njit

from . import integrator as hybrid
from .ground import ran_out
from .impact import impact_reset
from .integrator import Watch
from .layout import (
    BACKWARD,
    D_SIZE,
    DIVERGED,
    EV_COLS,
    EV_T,
    FORWARD,
    G_BACK,
    G_SLACK,
    G_STROKE_TURN,
    G_TERRAIN_END,
    G_TOUCH,
    GUARD_DIRECTION,
    N_CABLES,
    N_GUARDS,
    N_HALVES,
    NY,
    WALKING,
    EndCause,
)
from .walker import close_work
from .witness import Fate, free_cable, judge, judge_new_stance, judge_touchdown, relock, watch_switches

MAX_RESETS = 2 * N_HALVES  # touchdowns one event can hold: each wheel's forward and backward


class Rules(NamedTuple):
    """How a hybrid loop treats its events."""

    stop_on_lift_off: bool  # a lift-off ends the run (else it is only recorded)
    work: bool  # the state carries the actuators' work: watch the sign changes of their powers
    lock: bool  # lock the tension-only cables' regimes (the run; the return map does not)
    chatter_s: float  # a guard firing again within this many seconds is chattering


class Counts(NamedTuple):
    """A hybrid loop's counters that its events change."""

    n_events: int  # touchdowns recorded (rows of Loop.events)
    n_front_steps: int  # forward touchdowns of the front wheel
    n_unlocated: int  # guards switched off for chattering (their later switches go unlocated)


class Resets(NamedTuple):
    """The resets of the last event, a row each in the order applied (at most MAX_RESETS)."""

    half: np.ndarray  # int: the wheel (REAR, FRONT)
    step: np.ndarray  # int: FORWARD or BACKWARD
    y_before: np.ndarray  # (MAX_RESETS, NY): the state just before the reset ...
    data_before: np.ndarray  # (MAX_RESETS, D_SIZE): ... with its run state
    y_after: np.ndarray  # the same just after
    data_after: np.ndarray


class Loop(NamedTuple):
    """A hybrid loop's arrays, changed in place by the integrator and the events."""

    watch: Watch  # the guards' directions, which are watched, their minima, which fired
    last_switch: np.ndarray  # when each guard last fired (-inf: never), for the chatter rule
    events: np.ndarray  # the touchdown records (layout.EV_*), a row each
    resets: Resets  # the last event's resets
    g: np.ndarray  # scratch: guard values


class Handled(NamedTuple):
    """What :func:`handle_event` returns."""

    fate: Fate
    counts: Counts
    ended: bool  # the loop must stop: its fate says why
    switched: bool  # the terminal guards let the event go on to the switches and resets
    n_resets: int  # rows of Loop.resets filled by this event


@njit(cache=True)
def new_loop(p, max_events, rules):
    """A Loop for a run with room for ``max_events`` touchdowns: every guard watched in its table
    direction except the switches this model lacks (``witness.watch_switches``), no minima yet."""
    active = np.ones(N_GUARDS, dtype=np.bool_)
    watch_switches(active, p, rules.work)
    watch = Watch(GUARD_DIRECTION.copy(), active, np.full(N_GUARDS, np.inf),
                  np.zeros(N_GUARDS, dtype=np.bool_))
    resets = Resets(np.zeros(MAX_RESETS, dtype=np.int64), np.zeros(MAX_RESETS, dtype=np.int64),
                    np.empty((MAX_RESETS, NY)), np.empty((MAX_RESETS, D_SIZE)),
                    np.empty((MAX_RESETS, NY)), np.empty((MAX_RESETS, D_SIZE)))
    return Loop(watch, np.full(N_GUARDS, -np.inf), np.empty((max_events, EV_COLS)), resets,
                np.empty(N_GUARDS))


@njit(cache=True)
def _stopped(code, y, fate):
    """The fate when the integrator stopped (``code``) at anything but a finite event, and
    whether it did: the end of the span (the cause stays), Ctrl-C, or a solver failure (no
    accepted step, the step budget spent, or a non-finite state)."""
    if code == hybrid.REACHED_END:
        return fate, True
    if code == hybrid.INTERRUPTED:
        return Fate(fate.outcome, EndCause.INTERRUPTED.value, fate.lift_off_t, fate.lift_off_wheel), True
    finite = True
    for j in range(y.shape[0]):
        if not np.isfinite(y[j]):
            finite = False
    if code != hybrid.EVENT or not finite:
        return Fate(DIVERGED, EndCause.SOLVER.value, fate.lift_off_t, fate.lift_off_wheel), True
    return fate, False


@njit(cache=True)
def _note_switches(t, p, loop, chatter_s):
    """The chatter rule for the guards from G_SLACK on that fired at t; returns how many it
    switched off."""
    direction, active, _, fired = loop.watch
    last_switch = loop.last_switch
    n_off = 0
    for j in range(G_SLACK, N_GUARDS):
        if fired[j]:
            if t - last_switch[j] < chatter_s:
                active[j] = False
                n_off += 1
                if j < G_STROKE_TURN:  # a cable's switch: its force law follows its state
                    free_cable(p, direction, (j - G_SLACK) % N_CABLES)
            last_switch[j] = t
    return n_off


@njit(cache=True)
def _keep(rows, r, y, data):
    """Row r of ``rows`` (a state's and a run state's) := y[:NY], data."""
    y_rows, data_rows = rows
    for j in range(NY):
        y_rows[r, j] = y[j]
    for j in range(D_SIZE):
        data_rows[r, j] = data[j]


@njit(cache=True)
def _touchdowns(t, y, p, loop, fate, counts, rules):
    """Each fired touchdown's reset (module docstring, 5.). Returns (fate, counts, n_resets)."""
    n_events = counts.n_events
    n_front_steps = counts.n_front_steps
    resets = loop.resets
    fired = loop.watch.fired
    events = loop.events
    n_resets = 0
    for half in range(N_HALVES):
        for step in (FORWARD, BACKWARD):
            if not fired[(G_TOUCH if step == FORWARD else G_BACK) + half]:
                continue
            if n_events >= events.shape[0]:
                fate = Fate(DIVERGED, EndCause.EVENTS_FULL.value, fate.lift_off_t, fate.lift_off_wheel)
                break
            resets.half[n_resets] = half
            resets.step[n_resets] = step
            _keep((resets.y_before, resets.data_before), n_resets, y, p.data)
            impact_reset(y, p, half, step, events[n_events])
            _keep((resets.y_after, resets.data_after), n_resets, y, p.data)
            n_resets += 1
            watch_switches(loop.watch.active, p, rules.work)
            events[n_events, EV_T] = t
            n_events += 1
            fate, n_front_steps = judge_touchdown(y, p, half, step, t, fate, n_front_steps)
            if fate.outcome == WALKING and ran_out(p):  # the step terrain's draws: as its end
                fate = Fate(WALKING, G_TERRAIN_END, fate.lift_off_t, fate.lift_off_wheel)
    return fate, Counts(n_events, n_front_steps, counts.n_unlocated), n_resets


@njit(cache=True)
def handle_event(code, t, y, p, loop, fate, counts, rules):
    """After ``integrate_to_event`` stopped at (t, y) with ``code``: the run's fate, and at an
    event everything the walker does there (module docstring). Returns a :class:`Handled`."""
    fate, ended = _stopped(code, y, fate)
    if ended:
        return Handled(fate, counts, True, False, 0)
    close_work(y, p)  # every event ends a stretch in which no actuator power changed sign
    # Terminal guards first: a fall or collapse ends the run before any reset.
    fate = judge(loop.watch.fired, t, fate, rules.stop_on_lift_off)
    if fate.outcome != WALKING or fate.cause == G_TERRAIN_END:
        return Handled(fate, counts, True, False, 0)
    n_off = _note_switches(t, p, loop, rules.chatter_s)
    counts = Counts(counts.n_events, counts.n_front_steps, counts.n_unlocated + n_off)
    if rules.lock:
        relock(t, y, p, loop.watch.direction, False)
    fate, counts, n_resets = _touchdowns(t, y, p, loop, fate, counts, rules)
    if fate.outcome != WALKING or fate.cause == G_TERRAIN_END:
        return Handled(fate, counts, True, True, n_resets)
    if n_resets > 0:
        if rules.lock:
            relock(t, y, p, loop.watch.direction, True)
        fate = judge_new_stance(t, y, p, loop.g, loop.watch.g_min, fate, rules.stop_on_lift_off)
    return Handled(fate, counts, fate.outcome != WALKING, True, n_resets)
