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
from ..metrics import distance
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
    :meth:`trajectory`); without it only the events are kept.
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
        self.y = start_vector(config, start)
        self._work = 0.0
        self.t = 0.0
        self._h = 0.0
        self._lift_off = (math.inf, K.NO_HALF)
        self._t_last_rear = math.inf  # the kernel's "none": the rear's last step is the start
        self._options = kernel_options(r, max_steps(r.t_end))
        if samples and r.output_rate > 0:
            n_out = int(math.floor(r.t_end * r.output_rate + 1e-9)) + 1
            self._out_times = np.arange(n_out) / r.output_rate
        else:
            self._out_times = np.empty(0)
        self._samples: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._out_k = 0
        self._events: list[np.ndarray] = []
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
        if corrections.shape != (K.N_FB,) or not np.all(np.isfinite(corrections)):
            raise ParameterError(f"corrections must be {K.N_FB} finite numbers")
        d = self.data
        d[K.D_FB_FROM:K.D_FB_FROM + K.N_FB] = d[K.D_FB_TO:K.D_FB_TO + K.N_FB]
        d[K.D_FB_TO:K.D_FB_TO + K.N_FB] = corrections
        # All corrections 0 at both ends: the strokes are the phase controller's, computed by
        # its own code (the same numbers, to the bit, at less cost).
        moving = d[K.D_FB_FROM:K.D_FB_TO + K.N_FB].any()
        d[K.D_FB_CLOCK] = self._clock_code if moving else K.FB_OFF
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
        return actuator_work(self.config, self.y, self.data)[0]

    def advance(self, dt: float | None = None) -> Segment:
        """Run to the front wheel's next forward touchdown (its reset applied), or for ``dt``
        seconds when given, or to the run's t_end, whichever comes first; a failure on the way
        ends the run. Returns what the stretch did."""
        if self.outcome is not Outcome.WALKING or self.t >= self.config.run.t_end:
            raise ParameterError("the run has ended")
        r = self.config.run
        t_end = r.t_end if dt is None else min(self.t + dt, r.t_end)
        stop = 1 if dt is None else 0
        y0, feet0, work0, t0 = self.y, self.feet, self._work, self.t
        times = self._out_times[self._out_k:]
        while True:
            p = K.Packed(self._model, self.data)
            res = K.simulate_kernel(p, self.y, self.t, t_end, self._options, times,
                                    r.stop_on_lift_off, _EVENTS_PER_STEP, stop,
                                    self._t_last_rear, self._h, self._lift_off[0],
                                    self._lift_off[1])
            if res.cause == Cause.INTERRUPTED:
                raise KeyboardInterrupt
            if res.cause != K.G_TERRAIN_END:
                break
            # The random terrain ran out: draw it twice as far (the same up to here) and redo.
            self._scale *= 2
            self._model = pack(self.config, self.start, ground_scale=self._scale).model
        self.y = res.y_final
        self.data = res.data_final
        self.t = float(res.t_final)
        self._h = float(res.h_last)
        if not math.isnan(res.lift_off_t):
            self._lift_off = (float(res.lift_off_t), int(res.lift_off_wheel))
        self._t_last_rear = float(self.data[K.D_LAST_STEP + K.REAR])
        k = res.out_k
        if k:
            self._samples.append((res.out_y[:k].copy(), res.out_feet[:k].copy(),
                                  res.out_work[:k].copy()))
            self._out_k += k
        events = res.events[:res.n_events].copy()
        self._events.append(events)
        np.minimum(self._g_min, res.g_min, out=self._g_min)
        self._n_steps += int(res.n_steps)
        self._n_rhs += int(res.n_rhs)
        self._work = self.work_pos
        self.outcome = Outcome.from_code(int(res.outcome))
        front = events[(events[:, K.EV_WHEEL] == K.FRONT) & (events[:, K.EV_DIR] == K.FORWARD), K.EV_T]
        if len(front):
            self.n_front_steps += len(front)
            times = np.concatenate([[self._t_last_front], front])
            if not math.isnan(times[-2]):
                self.last_period_s = float(times[-1] - times[-2])
            self._t_last_front = float(front[-1])
        cause = Cause(int(res.cause))
        stepped = cause is _STEPPED and self.outcome is Outcome.WALKING
        # Keep the run "walking to t_end": the stop after one step is this class's, not a cause.
        self.cause = _T_END if stepped else cause
        feet1 = self.data[K.D_FEET:K.D_FEET + 4]
        phi = self.config.walker.phi
        return Segment(self.outcome, cause, bool(stepped), t0, self.t,
                       distance(y0, feet0, self.y, feet1, self.config), self._work - work0,
                       float(along_slope(feet1[2] - feet0[2], feet1[3] - feet0[3], phi)))

    @property
    def done(self) -> bool:
        """The run has ended: it failed, or reached t_end."""
        return self.outcome is not Outcome.WALKING or self.t >= self.config.run.t_end

    def raw(self) -> RawRun:
        """The run so far as one kernel result (events, samples, books)."""
        events = (np.concatenate(self._events) if self._events
                  else np.empty((0, K.EV_COLS)))
        n_y = len(self.y)
        if self._samples:
            out_y = np.concatenate([s[0] for s in self._samples])
            out_feet = np.concatenate([s[1] for s in self._samples])
            out_work = np.concatenate([s[2] for s in self._samples])
        else:
            out_y, out_feet, out_work = np.empty((0, n_y)), np.empty((0, 4)), np.empty(0)
        lift_t, lift_wheel = self._lift_off
        return RawRun(self.outcome.code, self.cause.value, self.t, self.y.copy(), self.data.copy(), events,
                      self._out_times[:self._out_k], out_y, out_feet, out_work,
                      self._g_min.copy(), math.nan if lift_t == math.inf else lift_t,
                      lift_wheel, self._n_steps, self._n_rhs, np.asarray(self._model))

    def trajectory(self) -> Trajectory:
        """The run so far as a :class:`Trajectory` (summary, events, time series)."""
        return Trajectory(self.config, self.start, self.raw())

