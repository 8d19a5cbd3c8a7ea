"""A run advanced one decision at a time (docs/model.md, "Feedback controllers").

:class:`Stepper` runs the compiled hybrid loop up to the front wheel's next forward touchdown (a
step-to-step controller's decision point) or for a fixed time (a controller that decides every
``control_dt`` seconds), and goes on from there with the integrator's next step size and the
run's books (the feet, the last steps' times, the actuators' work, the first lift-off) carried
over, so that runs in a row take the very steps the one run of ``spinewalk.simulate`` takes: with
no correction set, its events and final state are the plain run's to the bit.

Between decisions the controller's memory (the run-state slots ``D_FB_*``) holds each
actuator's amplitude and phase correction at the last decision and the target set now; the
strokes blend from one to the other over the next step (or interval) with the ramp's shape, so
that every stroke and its rate stay continuous where a target changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _kernel as K
from ..metrics import hub_midpoint
from ..model.geometry import State, along_slope, check_start, rest_state
from ..model.outcomes import Cause, Outcome
from ..model.packing import actuator_work, pack, start_vector
from ..model.params import AMPLITUDES, PHASES, TORQUE_PHASES, TORQUES, Config, ParameterError
from ..simulate import RawRun, Trajectory, kernel_options, max_steps

#: The controller's corrections, in the memory's order (layout ``D_FB_FROM``): the amplitudes of
#: the four cables and the two hinges, then their phases (docs/model.md's parameter names).
CORRECTIONS = AMPLITUDES + TORQUES + PHASES + TORQUE_PHASES
N_CORRECTIONS = len(CORRECTIONS)
assert N_CORRECTIONS == K.N_FB
CLOCKS = ("phase", "time")
_STEPPED = Cause(K.EndCause.FRONT_STEPS.value)
_T_END = Cause(K.EndCause.T_END.value)
# Room for touchdowns in one front step: each wheel's forward and backward ones, and more.
_EVENTS_PER_STEP = 68


def correction_index(name: str) -> int:
    """The memory slot of correction ``name`` (one of :data:`CORRECTIONS`), ParameterError else."""
    try:
        return CORRECTIONS.index(name)
    except ValueError:
        raise ParameterError(f"unknown correction '{name}' (known: {', '.join(CORRECTIONS)})") from None


def check_corrections(config: Config, names) -> tuple[int, ...]:
    """The memory slots of ``names``, checked: a correction acts on an actuator that the
    phase controller drives (nonzero amplitude), whose work the run carries."""
    act = config.actuation
    if act.controller != "phase":
        raise ParameterError("step-to-step feedback corrects the phase controller's strokes: set "
                             "controller = phase (docs/model.md, Feedback controllers)")
    driven = set(act.driven_actuators)
    slots = []
    for name in names:
        slot = correction_index(name)
        if slot % K.N_ACTUATORS not in driven:
            base = CORRECTIONS[slot % K.N_ACTUATORS]
            raise ParameterError(f"correction '{name}' acts on an actuator the phase controller "
                                 f"does not drive: give it a nonzero amplitude ({base})")
        slots.append(slot)
    if len(set(slots)) != len(slots):
        raise ParameterError(f"corrections named twice: {', '.join(names)}")
    return tuple(slots)


@dataclass(frozen=True)
class Segment:
    """What one :meth:`Stepper.advance` did."""

    outcome: Outcome  # WALKING unless the walker failed on the way
    cause: Cause
    stepped: bool  # it ended at the front wheel's forward touchdown
    t0: float  # [s]
    t1: float  # [s]
    progress_m: float  # the hubs' midpoint's advance along the mean slope
    work_pos_J: float  # positive actuator work done in it
    front_advance_m: float  # the front foot's advance along the mean slope

    @property
    def failed(self) -> bool:
        return self.outcome is not Outcome.WALKING

    @property
    def at_end(self) -> bool:
        """It reached the run's t_end."""
        return self.cause is Cause(K.EndCause.T_END.value) and not self.failed


class Stepper:
    """One run of ``config`` from ``start`` (Eq. 22 when None), advanced a decision at a time.

    ``clock`` says over what a new target blends in: ``phase``, the front step that follows (the
    gait phase s, for decisions at front touchdowns), or ``time``, the interval given to
    :meth:`advance`. ``samples`` keeps the time series at ``config.run.output_rate`` (for
    :meth:`trajectory`); without it only the events are kept. ``y`` and ``data`` are the state
    and the run state now, updated in place by each :meth:`advance` (copy them to keep them).
    """

    def __init__(self, config: Config, start: State | None = None, *, clock: str = "phase",
                 samples: bool = False):
        if clock not in CLOCKS:
            raise ParameterError(f"unknown clock '{clock}' (known: {', '.join(CLOCKS)})")
        if start is None:
            start = rest_state(config)
        check_start(start, config)
        self.config = config
        self.start = start
        r = config.run
        self._scale = 1
        packed = pack(config, start)
        self._model = packed.model
        self.data = packed.data.copy()
        self._clock_code = K.FB_PHASE if clock == "phase" else K.FB_TIME
        self.clock = clock
        self._driven = np.array(config.actuation.driven_actuators, dtype=int)
        self.y = start_vector(config, start)
        self._work = 0.0
        self.t = 0.0
        self._h = 0.0
        self._lift_off = (math.inf, K.NO_HALF)
        self._t_last_rear = math.inf  # the kernel's "none": the rear's last step is the start
        self._options = kernel_options(r, max_steps(r.t_end))
        self._t_end = float(r.t_end)
        self._stop_on_lift_off = bool(r.stop_on_lift_off)
        self._R = float(config.walker.R)
        self._phi = float(config.walker.phi)
        self._extra_work = bool(config.driven_extra_cables)
        self._no_work = len(self.y) == K.NY or not (len(self._driven) or self._extra_work)
        self._work_base = K.D_WORK_BASE + self._driven
        # The hubs' midpoint now: where the next segment's progress starts from.
        self._mid = hub_midpoint(self.y, self.data[K.D_FEET:K.D_FEET + 4], self._R)
        if samples and r.output_rate > 0:
            n_out = int(math.floor(r.t_end * r.output_rate + 1e-9)) + 1
            self._out_times = np.arange(n_out) / r.output_rate
        else:
            self._out_times = np.empty(0)
        # The run's books, kept in place by the kernel (_kernel.advance_run): the samples, the
        # touchdowns (room grows as needed) and each guard's minimum.
        n_out = len(self._out_times)
        self._out_y = np.empty((n_out, len(self.y)))
        self._out_feet = np.empty((n_out, 4))
        self._out_work = np.empty(n_out)
        self._out_k = 0
        self._events = np.empty((4 * _EVENTS_PER_STEP, K.EV_COLS))
        self._n_events = 0
        self._g_min = np.full(K.N_GUARDS, np.inf)
        self._n_steps = 0
        self._n_rhs = 0
        self.outcome = Outcome.WALKING
        self.cause = Cause(K.EndCause.T_END.value)
        self.n_front_steps = 0
        self.last_period_s = math.nan  # the last front step's duration
        self._t_last_front = math.nan

    # ---- the controller's memory ---------------------------------------------------------------
    @property
    def target(self) -> np.ndarray:
        """The corrections the strokes blend to over the step (or interval) under way."""
        return self.data[K.D_FB_TO:K.D_FB_TO + K.N_FB].copy()

    def set_target(self, corrections: np.ndarray, dt: float | None = None) -> None:
        """Set the next step's (or the next ``dt`` seconds') target corrections (memory order,
        :data:`CORRECTIONS`): the strokes blend from the current corrections, the last target,
        to these. Call it at a decision point (after :meth:`advance` or at the start)."""
        corrections = np.asarray(corrections, dtype=float)
        if corrections.shape != (K.N_FB,) or not np.isfinite(corrections).all():
            raise ParameterError(f"corrections must be {K.N_FB} finite numbers")
        d = self.data
        d[K.D_FB_FROM:K.D_FB_FROM + K.N_FB] = d[K.D_FB_TO:K.D_FB_TO + K.N_FB]
        d[K.D_FB_TO:K.D_FB_TO + K.N_FB] = corrections
        # Decided once for the step, not at each right-hand side: all corrections 0, the phase
        # controller's own strokes; constant amplitudes, its strokes with them; else the blend.
        d[K.D_FB_CLOCK] = K.memory_mode(d, self._clock_code)
        if self.clock == "time":
            if dt is None or not dt > 0:
                raise ParameterError("a time-clocked target needs its interval dt > 0 s")
            d[K.D_FB_T0] = self.t
            d[K.D_FB_DT] = dt

    # ---- running ------------------------------------------------------------------------------
    @property
    def feet(self) -> np.ndarray:
        return self.data[K.D_FEET:K.D_FEET + 4].copy()

    @property
    def work_pos(self) -> float:
        """Positive actuator work W+ so far [J] (Trajectory.actuator_work's rule)."""
        if self._no_work:
            return 0.0
        if self._extra_work:  # the driven extra cables' W_x, W_x+ follow the W_j
            return actuator_work(self.config, self.y, self.data)[0]
        d = self.data
        base = d[self._work_base]
        return float(d[K.D_WORK_POS] + np.maximum(self.y[K.Y_WORK:] - base, 0.0).sum())

    def advance(self, dt: float | None = None) -> Segment:
        """Run to the front wheel's next forward touchdown (its reset applied), or for ``dt``
        seconds when given, or to the run's t_end, whichever comes first; a failure on the way
        ends the run. Returns what the stretch did."""
        if self.outcome is not Outcome.WALKING or self.t >= self._t_end:
            raise ParameterError("the run has ended")
        t_end = self._t_end if dt is None else min(self.t + dt, self._t_end)
        stop = 1 if dt is None else 0
        feet0 = self.data[K.D_FEET:K.D_FEET + 4].copy()
        mid0, work0, t0 = self._mid, self._work, self.t
        if len(self._events) - self._n_events < _EVENTS_PER_STEP:
            self._events = np.concatenate([self._events, np.empty_like(self._events)])
        while True:
            (code, cause, t, h, lift_t, lift_wheel, n_events, n_samples, n_steps, n_rhs, front,
             t_front, t_front_before) = K.advance_run(
                self._model, self.data, self.y, t0, t_end, self._options,
                self._out_times[self._out_k:], self._stop_on_lift_off, _EVENTS_PER_STEP, stop,
                self._t_last_rear, self._h, self._lift_off[0], self._lift_off[1], self._g_min,
                self._events, self._n_events, self._out_y, self._out_feet, self._out_work,
                self._out_k)
            if cause == Cause.INTERRUPTED:
                raise KeyboardInterrupt
            if cause != K.G_TERRAIN_END:
                break
            # The random terrain ran out: draw it twice as far (the same up to here) and redo.
            self._scale *= 2
            self._model = pack(self.config, self.start, ground_scale=self._scale).model
        y, d = self.y, self.data
        self.t = t
        self._h = h
        if not math.isnan(lift_t):
            self._lift_off = (lift_t, lift_wheel)
        self._t_last_rear = float(d[K.D_LAST_STEP + K.REAR])
        self._out_k += n_samples
        self._n_events += n_events
        self._n_steps += n_steps
        self._n_rhs += n_rhs
        self._work = self.work_pos
        self.outcome = outcome = Outcome.from_code(code)
        if front:
            self.n_front_steps += front
            before = self._t_last_front if front == 1 else t_front_before
            if not math.isnan(before):
                self.last_period_s = t_front - before
            self._t_last_front = t_front
        cause = Cause(cause)
        stepped = cause is _STEPPED and outcome is Outcome.WALKING
        # Keep the run "walking to t_end": the stop after one step is this class's, not a cause.
        self.cause = _T_END if stepped else cause
        feet1 = d[K.D_FEET:K.D_FEET + 4]
        self._mid = mid1 = hub_midpoint(y, feet1, self._R)
        phi = self._phi
        return Segment(outcome, cause, stepped, t0, self.t,
                       float(along_slope(mid1[0] - mid0[0], mid1[1] - mid0[1], phi)),
                       self._work - work0,
                       float(along_slope(feet1[2] - feet0[2], feet1[3] - feet0[3], phi)))

    @property
    def done(self) -> bool:
        """The run has ended: it failed, or reached t_end."""
        return self.outcome is not Outcome.WALKING or self.t >= self._t_end

    def raw(self) -> RawRun:
        """The run so far as one kernel result (events, samples, books)."""
        k = self._out_k
        lift_t, lift_wheel = self._lift_off
        return RawRun(self.outcome.code, self.cause.value, self.t, self.y.copy(), self.data.copy(),
                      self._events[:self._n_events].copy(), self._out_times[:k],
                      self._out_y[:k].copy(), self._out_feet[:k].copy(), self._out_work[:k].copy(),
                      self._g_min.copy(), math.nan if lift_t == math.inf else lift_t,
                      lift_wheel, self._n_steps, self._n_rhs, np.asarray(self._model))

    def trajectory(self) -> Trajectory:
        """The run so far as a :class:`Trajectory` (summary, events, time series)."""
        return Trajectory(self.config, self.start, self.raw())

