"""The hybrid run loop (integrate, hand each event to ``events.handle_event``) and the observables
of a run."""

from typing import NamedTuple

import numpy as np
from numba import njit

from .events import Counts, Rules, handle_event, new_loop
from .ground import start_normals
from .integrator import Samples, System, integrate_to_event
from .layout import (
    D_FEET,
    D_FOOT_X,
    D_FOOT_Z,
    D_LAST_STEP,
    D_REGIME,
    EV_DIR,
    EV_T,
    EV_WHEEL,
    FORWARD,
    FRONT,
    G_LIFT_F,
    G_LIFT_R,
    G_TERRAIN_END,
    N_CABLES,
    N_FEET,
    N_GUARDS,
    N_HALVES,
    N_OBS,
    NO_HALF,
    OBS_ELASTIC,
    OBS_GRAVITY,
    OBS_HINGE_POWER,
    OBS_HUB_X,
    OBS_HUB_Z,
    OBS_KINETIC,
    OBS_NORMAL,
    OBS_POWER,
    OBS_STROKE,
    OBS_STROKE_RATE,
    OBS_TANGENTIAL,
    OBS_TENSION,
    OBS_TORQUE,
    P_N_EXTRA,
    P_R,
    REAR,
    REGIME_FREE,
    THETA,
    WALKING,
    Y_DAMP,
    EndCause,
    Packed,
)
from .walker import (
    actuators,
    carries_work,
    energy,
    extra_actuators,
    ground_reaction,
    hinge_power,
    mechanics_driven,
    positive_work,
    rhs,
    stage_alarm,
)
from .witness import Fate, _violated, guard, guards, judge, relock


class RunResult(NamedTuple):
    """What :func:`simulate_kernel` returns."""

    outcome: int  # layout: WALKING ...
    cause: int  # the guard that ended the run (G_*), or a layout.EndCause value
    t_final: float
    y_final: np.ndarray
    data_final: np.ndarray  # the run-state array at t_final
    events: np.ndarray  # the touchdown records (layout.EV_*): the first n_events rows
    n_events: int
    out_y: np.ndarray  # the state at each sample: the first out_k rows
    out_feet: np.ndarray  # the stance feet there (layout.D_FEET's order)
    out_work: np.ndarray  # the actuators' positive work W+ there (0 without work quadratures)
    out_k: int
    g_min: np.ndarray  # each guard's minimum over the accepted step ends and after the resets
    lift_off_t: float  # the first lift-off's time (NaN: none)
    lift_off_wheel: int  # ... and wheel (NO_HALF: none)
    n_steps: int
    n_rhs: int
    h_last: float  # the step the integrator would try next (a run that goes on from here)


class _Output(NamedTuple):
    """A run's time series: the requested sample times and the buffers for them."""

    times: np.ndarray
    y: np.ndarray
    feet: np.ndarray
    work: np.ndarray


@njit(cache=True)
def simulate_kernel(p_in, y0, t0, t_end, options, out_times, stop_on_lift_off, max_events,
                    stop_after_front_steps=0, t_last_rear=np.inf, h0=0.0, lift_off_t=np.inf,
                    lift_off_wheel=NO_HALF):
    """The hybrid run: integrate, and at each guard crossing apply the walker's reset or end the run.

    ``p_in`` is a ``Packed(model, data)``: the model is only read, the run works on a copy of the
    data (the start's feet; the last-step times are set to t0 here, the rear's to
    ``t_last_rear`` when given (finite; the default, inf, is none: not NaN, which numba's cache
    could never match, NaN being unequal to itself): a run that goes on from a front touchdown, the mesh method's).
    ``options`` is an ``integrator.Options``.

    A run that goes on where another stopped (``stop_after_front_steps``: a step-by-step
    controller's, ``spinewalk.control``) passes that one's ``h_last`` as ``h0`` (the step to try
    first; 0 lets the integrator choose) and its first lift-off (``lift_off_t``, inf: none, and
    ``lift_off_wheel``), so that the runs in a row take the steps the one run would take.

    Returns a :class:`RunResult`. Its ``cause`` is the index of the guard that ended the run, or
    one of ``layout.EndCause``: it reached t_end, the solver failed, the event buffer is full, it
    stopped after ``stop_after_front_steps`` > 0 front forward touchdowns (right after the last
    one's reset), or SIGINT arrived (``INTERRUPTED``: the outcome is then meaningless and the
    caller raises ``KeyboardInterrupt``).
    """
    p = Packed(p_in.model, p_in.data.copy())
    y = y0.copy()
    p.data[D_LAST_STEP + REAR] = t0 if t_last_rear == np.inf else t_last_rear
    p.data[D_LAST_STEP + FRONT] = t0
    start_normals(p)
    n_out = out_times.shape[0]
    out = _Output(out_times, np.empty((n_out, y.shape[0])),  # NY, or more with the actuators' work
                  np.empty((n_out, N_FEET)), np.zeros(n_out))
    rules = Rules(stop_on_lift_off, carries_work(y), True, options.chatter_s)
    loop = new_loop(p, max_events, rules)
    relock(t0, y, p, loop.watch.direction, True)
    fate = Fate(WALKING, EndCause.T_END.value, np.nan if lift_off_t == np.inf else lift_off_t,
                lift_off_wheel)
    counts = Counts(0, 0, 0)
    t = t0
    out_k = 0
    n_steps = 0
    n_rhs = 0
    h = h0

    # A start that already breaks a terminal condition ends at once.
    guards(t, y, p, loop.g)
    for i in range(N_GUARDS):
        loop.watch.g_min[i] = loop.g[i]
    fate = judge(_violated(loop.g), t, fate, stop_on_lift_off)
    if fate.outcome == WALKING:
        fate, counts, t, out_k, n_steps, n_rhs, h = _loop(p, y, t, t_end, options, out, loop,
                                                          fate, rules, stop_after_front_steps, h)
    return RunResult(fate.outcome, fate.cause, t, y, p.data, loop.events, counts.n_events, out.y,
                     out.feet, out.work, out_k, loop.watch.g_min, fate.lift_off_t,
                     fate.lift_off_wheel, n_steps, n_rhs, h)


@njit(cache=True)
def advance_run(model, data, y, t0, t_end, options, out_times, stop_on_lift_off, max_events,
                stop_after_front_steps, t_last_rear, h0, lift_off_t, lift_off_wheel, g_min,
                events, n_events, out_y, out_feet, out_work, out_k):
    """One stretch of a run that goes on where the last one stopped (a step-by-step controller's,
    ``spinewalk.control.Stepper``): :func:`simulate_kernel` from (t0, ``y``) with the model
    vector ``model`` and the run state ``data``, the sample times ``out_times`` (those still to
    come), its books kept in place in the caller's arrays rather than returned, so that a call
    costs no more than it must.

    Unless it ends at the end of the terrain or at Ctrl-C (nothing is then written: the caller
    redoes the stretch or stops), it writes ``y`` and ``data`` (the state and run state at its
    end), lowers ``g_min`` to each guard's minimum over it, writes its touchdowns into ``events``
    from row ``n_events`` (room for ``max_events`` rows) and its samples into ``out_y``,
    ``out_feet``, ``out_work`` from row ``out_k``. Returns (outcome, cause, t_final, h_last,
    lift_off_t, lift_off_wheel, touchdowns, samples, n_steps, n_rhs, front, t_front,
    t_front_before): those of :func:`simulate_kernel`, how many touchdowns and samples it
    wrote, and the front wheel's forward touchdowns among them: how many, the last one's time
    and the one's before it (NaN: none).
    """
    res = simulate_kernel(Packed(model, data), y, t0, t_end, options, out_times, stop_on_lift_off,
                          max_events, stop_after_front_steps, t_last_rear, h0, lift_off_t,
                          lift_off_wheel)
    n_new = res.n_events
    front = 0
    t_front = np.nan
    t_front_before = np.nan
    if res.cause != G_TERRAIN_END and res.cause != EndCause.INTERRUPTED.value:
        y[:] = res.y_final
        data[:] = res.data_final
        for i in range(N_GUARDS):
            g_min[i] = min(g_min[i], res.g_min[i])
        for e in range(n_new):
            events[n_events + e] = res.events[e]
            if res.events[e, EV_WHEEL] == FRONT and res.events[e, EV_DIR] == FORWARD:
                front += 1
                t_front_before = t_front
                t_front = res.events[e, EV_T]
        for k in range(res.out_k):
            out_y[out_k + k] = res.out_y[k]
            out_feet[out_k + k] = res.out_feet[k]
            out_work[out_k + k] = res.out_work[k]
    return (res.outcome, res.cause, res.t_final, res.h_last, res.lift_off_t, res.lift_off_wheel,
            n_new, res.out_k, res.n_steps, res.n_rhs, front, t_front, t_front_before)


@njit(cache=True)
def _loop(p, y, t, t_end, options, out, loop, fate, rules, stop_after_front_steps, h):
    """The run's loop from (t, y), trying the step ``h`` first (0: the integrator's choice), until
    it ends; returns (fate, counts, t, out_k, n_steps, n_rhs, h).

    A driven run's quadratures (E_damp, each W_j) restart from 0 in every stretch between events,
    so that the step control holds each stretch's integral to rtol, not the run's total so far
    (its actuators may pump many times E(0) through the cables). A passive run keeps its
    quadrature whole: its steps, and so its numbers, stay those of earlier versions."""
    system = System(rhs, guards, guard, stage_alarm)
    first = Y_DAMP if rules.work else y.shape[0]
    base = np.zeros(y.shape[0])
    counts = Counts(0, 0, 0)
    out_k = 0
    n_steps = 0
    n_rhs = 0
    while True:
        k_before = out_k
        if fate.lift_off_wheel >= 0:  # only the first lift-off is reported
            loop.watch.active[G_LIFT_R] = False
            loop.watch.active[G_LIFT_F] = False
        for j in range(first, y.shape[0]):
            base[j] = y[j]
            y[j] = 0.0
        seg = integrate_to_event(system, p, loop.watch, options, t, y, t_end, h,
                                 Samples(out.times, out.y, out_k), options.max_steps - n_steps)
        t = seg.t
        h = seg.h
        out_k = seg.out_k
        n_steps += seg.n_steps
        n_rhs += seg.n_rhs
        for j in range(first, y.shape[0]):
            y[j] += base[j]
        _fill_samples(out, k_before, out_k, first, base, p, rules.work)
        ev = handle_event(seg.code, t, y, p, loop, fate, counts, rules)
        fate = ev.fate
        counts = ev.counts
        if ev.ended:
            break
        if stop_after_front_steps > 0 and counts.n_front_steps >= stop_after_front_steps:
            fate = Fate(fate.outcome, EndCause.FRONT_STEPS.value, fate.lift_off_t, fate.lift_off_wheel)
            break
    return fate, counts, t, out_k, n_steps, n_rhs, h


@njit(cache=True)
def _fill_samples(out, k_from, k_to, first, base, p, work):
    """Complete the samples k_from <= k < k_to of one stretch: add back the quadratures' bases
    (from index ``first``), and record the stance feet and, for a run with work quadratures,
    the positive work (the stretch's W_j bases hold for them)."""
    out_y, out_feet, out_work, data = out.y, out.feet, out.work, p.data
    for k in range(k_from, k_to):
        for j in range(first, out_y.shape[1]):
            out_y[k, j] += base[j]
        for j in range(N_FEET):
            out_feet[k, j] = data[D_FEET + j]
        if work:
            out_work[k] = positive_work(out_y[k], p)


@njit(cache=True)
def observe_extra(ts, ys, feet, p_in):
    """The extra cables' tensions [N], strokes [m] and actuator powers [W] at each sample (time
    ``ts[i]``, state ``ys[i]``, feet ``feet[i]``; ``walker.extra_actuators``): (3, samples,
    extra cables), tensions first."""
    n = ys.shape[0]
    out = np.empty((3, n, int(p_in.model[P_N_EXTRA])))
    p = Packed(p_in.model, p_in.data.copy())
    for i in range(n):
        for j in range(N_FEET):
            p.data[D_FEET + j] = feet[i, j]
        out[:, i, :] = extra_actuators(ts[i], ys[i], p)
    return out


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
    for j in range(N_CABLES):  # each sample's cables follow its state (it lies inside a regime's stretch)
        p.data[D_REGIME + j] = REGIME_FREE
    for i in range(n):
        y = ys[i]
        for j in range(N_FEET):
            p.data[D_FEET + j] = feet[i, j]
        start_normals(p)  # a terrain profile's normals under this sample's feet
        u, du, tau = actuators(ts[i], y, p)
        mech = mechanics_driven(ts[i], y, p, u, du, tau)
        acc, tension, force_r, force_f, power, stretch, rate = mech
        for j in range(N_CABLES):
            out[i, OBS_TENSION + j] = tension[j]
            out[i, OBS_STROKE + j] = u[j]
            out[i, OBS_STROKE_RATE + j] = du[j]
            out[i, OBS_POWER + j] = -tension[j] * du[j]
        for h in range(N_HALVES):
            out[i, OBS_TORQUE + h] = tau[h]
            out[i, OBS_HINGE_POWER + h] = hinge_power(y, tau, h)
            normal, tangential = ground_reaction(y, p, h, acc, force_r if h == REAR else force_f)
            out[i, OBS_NORMAL + h] = normal
            out[i, OBS_TANGENTIAL + h] = tangential
            out[i, OBS_HUB_X[h]] = p.data[D_FOOT_X[h]] + p.model[P_R] * np.sin(y[THETA[h]])
            out[i, OBS_HUB_Z[h]] = p.data[D_FOOT_Z[h]] + p.model[P_R] * np.cos(y[THETA[h]])
        kinetic, gravity, elastic = energy(ts[i], y, p)
        out[i, OBS_KINETIC] = kinetic
        out[i, OBS_GRAVITY] = gravity
        out[i, OBS_ELASTIC] = elastic
    return out


class Steps(NamedTuple):
    """What :func:`step_batch` returns, a row per start."""

    outcome: np.ndarray  # int: layout WALKING ... (WALKING: the front wheel stepped)
    cause: np.ndarray  # int: as RunResult.cause (EndCause.FRONT_STEPS where it stepped)
    t_final: np.ndarray  # the step's duration [s]; the rear's last forward step is at
    # data[:, D_LAST_STEP + REAR] - t_final relative to the new touchdown
    y: np.ndarray  # (n, NY): the state right after the front wheel's next forward touchdown
    data: np.ndarray  # (n, D_SIZE): the run state there (feet, the step terrain's offsets)
    n_rear: np.ndarray  # int: the rear wheel's forward touchdowns on the way
    n_done: int  # rows done (fewer than n only after Ctrl-C)


@njit(cache=True)
def step_batch(models, datas, ys, t_end, options, max_events):
    """One front step (up to the front wheel's next forward touchdown, its reset applied) from
    each start: the model vector ``models[i]`` (read-only rows: each start its own ground), the
    run state ``datas[i]`` and the state ``ys[i]``, for the mesh method's transitions. Each
    starts at t = 0 (the front's last step), the rear's last forward step at
    ``datas[i, D_LAST_STEP + REAR]`` (<= 0). A start that fails on the way, or takes longer than
    ``t_end``, keeps its outcome and cause. Stops after the row during which Ctrl-C arrived
    (``n_done``)."""
    n = ys.shape[0]
    outcome = np.empty(n, dtype=np.int64)
    cause = np.empty(n, dtype=np.int64)
    t_final = np.empty(n)
    y_out = np.empty((n, ys.shape[1]))
    data_out = np.empty((n, datas.shape[1]))
    n_rear = np.zeros(n, dtype=np.int64)
    no_samples = np.empty(0)
    for i in range(n):
        res = simulate_kernel(Packed(models[i], datas[i]), ys[i], 0.0, t_end, options, no_samples,
                              False, max_events, 1, datas[i, D_LAST_STEP + REAR])
        outcome[i] = res.outcome
        cause[i] = res.cause
        t_final[i] = res.t_final
        for j in range(ys.shape[1]):
            y_out[i, j] = res.y_final[j]
        for j in range(datas.shape[1]):
            data_out[i, j] = res.data_final[j]
        for e in range(res.n_events):
            if res.events[e, EV_WHEEL] == REAR and res.events[e, EV_DIR] == FORWARD:
                n_rear[i] += 1
        if res.cause == EndCause.INTERRUPTED.value:
            return Steps(outcome, cause, t_final, y_out, data_out, n_rear, i + 1)
    return Steps(outcome, cause, t_final, y_out, data_out, n_rear, n)
