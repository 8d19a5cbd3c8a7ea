"""One run of the walker: ``simulate()`` and the :class:`Trajectory` it returns.

``Outcome`` and ``Cause`` live in :mod:`spinewalk.model.outcomes` and are re-exported here.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _kernel as K
from .metrics import (
    cost_of_transport,
    distance,
    forward_steps,
    gait_period,
    poincare_states,
    walking_measures,
)
from .model.geometry import CABLES, COORDS, RATES, WHEELS, State, check_start, rest_state
from .model.outcomes import Cause, Outcome
from .model.packing import actuator_work, pack, start_vector
from .model.params import Actuation, Config, ParameterError, Run, Spine, Walker, make_config
from .summary import check_summary

if TYPE_CHECKING:  # xarray loads with the first time series or events table (start-up)
    import xarray as xr


UNITS = {"time": "s", "theta": "rad", "gamma": "rad", "dtheta": "rad/s", "dgamma": "rad/s",
         "hub_x": "m", "hub_z": "m", "foot_x": "m", "foot_z": "m", "tension": "N",
         "normal_force": "N", "tangential_force": "N", "kinetic_energy": "J",
         "gravity_energy": "J", "elastic_energy": "J", "total_energy": "J",
         "damping_loss": "J", "impact_loss": "J", "stroke": "m", "stroke_rate": "m/s",
         "actuator_force": "N", "actuator_power": "W", "actuator_work": "J",
         "actuator_net_work": "J", "hinge_torque": "N m", "hinge_power": "W"}
# The time series' variables that only a run with extra cables has (docs/model.md, General spine).
EXTRA_UNITS = {"extra_tension": "N", "extra_stroke": "m", "extra_power": "W"}


@dataclass(frozen=True)
class RawRun:
    """What the kernel returned, unconverted (for studies that run thousands of these)."""

    outcome: int
    cause: int
    t_final: float
    y_final: np.ndarray
    data_final: np.ndarray  # the run-state array at t_final (layout D_*: feet, last-step times)
    events: np.ndarray
    out_times: np.ndarray
    out_y: np.ndarray
    out_feet: np.ndarray
    out_work: np.ndarray  # positive actuator work W+ at each sample [J] (0: no work carried)
    g_min: np.ndarray
    lift_off_t: float
    lift_off_wheel: int
    n_steps: int
    n_rhs: int
    model: np.ndarray | None = None  # the packed model vector, its ground included (layout P_*)


#: How often a run is repeated on a terrain drawn twice as far (run_kernel).
_MAX_DOUBLINGS = 30


# Bytes the buffers of one run take: the kernel's time series (time, up to 15 states, 4 feet, W+)
# and, when the Trajectory's time series is built from them, its 31 observables and 52 columns of
# the Dataset. Extra cables add a few columns to these ~100 (their time series, and the driven
# ones' two work states), which the estimate leaves out: it has the margin of MEMORY_SHARE.
_BYTES_PER_SAMPLE = 8 * (1 + K.NY + K.N_ACTUATORS + 4 + 1 + K.N_OBS + 52)
_BYTES_PER_EVENT = 8 * K.EV_COLS
_EVENTS_PER_S = 200  # event buffer size; more touchdowns per second than this is chattering
# Runs below this size are not checked against the free memory (reading it costs ~50 us a run).
_UNCHECKED_BYTES = 256 * 2 ** 20
#: Share of the memory available now that one run's output may take: the rest is left to the
#: process's other data (and to other programs), so that a run too big is refused, not swapped.
MEMORY_SHARE = 0.5
#: A run at the default tolerances (rtol, atol <= 1e-10) whose energy balance misses this fraction
#: of E(0) is integrated again with both tolerances 10 times tighter, at most twice
#: (docs/model.md, "The integrator": runs that pump hundreds of E(0) through their dampers).
BALANCE_REL = 1e-8
_RETRY_TOLERANCES = 2
_RETRY_FACTOR = 10.0
_RETRY_ABOVE_RTOL = 1e-10


def available_memory() -> int | None:
    """Memory available to new allocations now [bytes] (Linux MemAvailable: free memory plus
    the caches the kernel can drop), or None where it cannot be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def output_bytes(n_samples: int, max_events: int) -> int:
    """Estimated bytes of a run's output buffers and of the time series built from them."""
    return n_samples * _BYTES_PER_SAMPLE + max_events * _BYTES_PER_EVENT


def check_output_fits(n_samples: int, max_events: int) -> None:
    """Refuse, before it starts, a run whose output cannot fit in memory (ParameterError)."""
    need = output_bytes(n_samples, max_events)
    if need < _UNCHECKED_BYTES:
        return
    free = available_memory()
    if free is None:
        return
    limit = int(MEMORY_SHARE * free)
    if need > limit:
        raise ParameterError(
            f"this run's output would take about {need / 2**30:.3g} GiB ({n_samples} time-series "
            f"samples, room for {max_events} touchdowns), more than the limit of "
            f"{limit / 2**30:.3g} GiB ({MEMORY_SHARE:.0%} of the {free / 2**30:.3g} GiB available); "
            f"lower output_rate (0 keeps events only) or t_end")


def run_kernel(config: Config, start: State, stop_after_front_steps: int = 0) -> RawRun:
    """Run the compiled hybrid simulation from ``start`` (already checked) for config.run.t_end.

    ``stop_after_front_steps`` > 0 ends the run right after that many front forward touchdowns
    (their reset applied): one or n iterates of the Poincare return map.

    Raises ParameterError for a run whose output cannot fit in memory, and KeyboardInterrupt
    (after running the installed SIGINT handler) when Ctrl-C arrives during the run.
    """
    r = config.run
    stop_after_front_steps = stop_after_front_steps or r.max_steps_front
    y0 = start_vector(config, start)
    if r.output_rate > 0:
        n_out = int(math.floor(r.t_end * r.output_rate + 1e-9)) + 1
    else:
        n_out = 0
    max_events = int(_EVENTS_PER_S * r.t_end) + 64
    if stop_after_front_steps > 0:  # both wheels step about as often: room for twice that
        max_events = min(max_events, 4 * stop_after_front_steps + 64)
    check_output_fits(n_out, max_events)
    out_times = np.arange(n_out) / r.output_rate if n_out else np.empty(0)
    from ._kernel.interrupt import call_deferring_sigint, redeliver_sigint  # numba: start-up

    # A run that reaches the end of its random terrain's knots (or of its step terrain's draws)
    # is run again on a terrain drawn twice as far: the same up to there, so that the result does
    # not depend on how far it was first drawn.
    for doubling in range(_MAX_DOUBLINGS):
        p = pack(config, start, ground_scale=2 ** doubling)
        res, late_interrupts = call_deferring_sigint(
            K.simulate_kernel, p, y0, 0.0, r.t_end, kernel_options(r, max_steps(r.t_end)),
            out_times, r.stop_on_lift_off, max_events, stop_after_front_steps)
        if res.cause == Cause.INTERRUPTED or late_interrupts:
            redeliver_sigint()
        if res.cause != K.G_TERRAIN_END:
            break
    else:  # pragma: no cover - 2**30 times the first reach
        raise ParameterError("the run outran its terrain 30 times over; lower t_end or set "
                             "max_steps_front")
    k = res.out_k
    return RawRun(int(res.outcome), int(res.cause), float(res.t_final), res.y_final, res.data_final,
                  res.events[:res.n_events], out_times[:k], res.out_y[:k], res.out_feet[:k],
                  res.out_work[:k], res.g_min, float(res.lift_off_t), int(res.lift_off_wheel),
                  int(res.n_steps), int(res.n_rhs), p.model)


def max_steps(t_end: float) -> int:
    """The integrator's step budget of a run of ``t_end`` seconds (beyond it: a solver failure)."""
    return 2_000_000 + int(100_000 * t_end)


def kernel_options(run: Run, steps: int, tighter: float = 1.0) -> K.Options:
    """The compiled kernels' numerical options from ``run``'s settings, with the step budget
    ``steps`` and the tolerances divided by ``tighter``; plain floats and ints, so that the
    kernels' compiled signature (and numba's cache entry) is always the same."""
    return K.Options(float(run.rtol / tighter), float(run.atol / tighter), float(run.max_step),
                     float(run.event_tol), float(run.simultaneous), int(steps),
                     float(K.CHATTER_S))


@dataclass(frozen=True)
class Trajectory:
    """The result of one run: outcome, touchdown events, time series and the summary."""

    config: Config
    start: State
    raw: RawRun = field(repr=False)

    @property
    def outcome(self) -> Outcome:
        """How the run ended."""
        return Outcome.from_code(self.raw.outcome)

    @property
    def cause(self) -> Cause:
        """Why the run ended (its ``str()`` and ``.message`` say it in words)."""
        return Cause(self.raw.cause)

    @property
    def t_final(self) -> float:
        """Time at which the run ended [s] (t_end when walking, else the failure time)."""
        return self.raw.t_final

    @property
    def final_state(self) -> State:
        return State.from_reduced(self.raw.y_final, self.raw.data_final[K.D_FEET:K.D_FEET + 4])

    @property
    def min_normal_force(self) -> float:
        """Smallest stance normal force seen at integrator steps and after impacts [N]."""
        return float(min(self.raw.g_min[K.G_LIFT_R], self.raw.g_min[K.G_LIFT_F]))

    @property
    def lift_off_time(self) -> float | None:
        """First time a stance normal force went negative [s], or None."""
        return None if math.isnan(self.raw.lift_off_t) else self.raw.lift_off_t

    @property
    def actuator_work(self) -> tuple[float, float]:
        """(W+, W_net) over the run [J]: the positive and the net work of the actuators, cables,
        hinges and driven extra cables (0, 0 for a run whose actuators cannot do work)."""
        return actuator_work(self.config, self.raw.y_final, self.raw.data_final)

    @cached_property
    def energy_balance(self) -> dict[str, float]:
        """E(0), E(t_final), impact and damping losses, the actuators' net work and the residual
        E(t) - E(0) + losses - W_net [J] (docs/model.md, Energy and Actuated spine)."""
        p0 = pack(self.config, self.start)
        y0, feet0 = self.start.reduced()
        e0 = sum(K.energy(0.0, y0, p0))
        e1 = sum(K.energy(self.raw.t_final, self.raw.y_final,
                          K.Packed(p0.model, self.raw.data_final)))
        impact = float(self.raw.events[:, K.EV_KE_LOSS].sum())
        damping = float(self.raw.y_final[K.Y_DAMP])
        work_net = self.actuator_work[1]
        w = self.config.walker
        # Datum of the relative residual: heights from the start's rear foot.
        e0_datum = e0 - w.total_mass * w.g * feet0[1]
        residual = e1 - e0 + impact + damping
        if self.config.driven:  # (passive: exactly the passive residual)
            residual -= work_net
        return {"E0_J": float(e0), "E_final_J": float(e1), "impact_loss_J": impact,
                "damping_loss_J": damping, "actuator_net_work_J": work_net,
                "residual_J": float(residual), "residual_rel": float(residual / abs(e0_datum))}

    @cached_property
    def measures(self) -> dict[str, Any]:
        m = walking_measures(self.raw.events, self.config)
        if self.outcome is not Outcome.WALKING:
            m = {k: None for k in m}
        return m

    def poincare(self) -> np.ndarray:
        """Section states after each front forward impact (see metrics.poincare_states)."""
        return poincare_states(self.raw.events, self.config)

    @cached_property
    def gait_period(self) -> int | None:
        if self.outcome is not Outcome.WALKING:
            return None
        r = self.config.run
        return gait_period(self.poincare(), r.max_period, r.gait_tol)

    def n_steps(self, wheel: int) -> int:
        """Forward steps of ``wheel`` (0 rear, 1 front)."""
        return len(forward_steps(self.raw.events, wheel))

    def summary(self) -> dict[str, Any]:
        """docs/model.md's measures of this run, JSON-ready (None where undefined); the fields
        are those of :data:`spinewalk.summary.SUMMARY_FIELDS`, checked."""
        m = self.measures
        e = self.energy_balance
        return check_summary({
            "outcome": self.outcome.value,
            "cause": self.cause.message,
            "t_end_s": self.t_final,
            "speed_mps": m["speed_mps"],
            "step_period_s": m["step_period_s"],
            "step_period_rear_s": m["step_period_rear_s"],
            "step_length_m": m["step_length_m"],
            "phase_lag": m["phase_lag"],
            "gait_period": self.gait_period,
            "distance_m": self.distance_m,
            "n_steps_front": self.n_steps(1),
            "n_steps_rear": self.n_steps(0),
            "energy_residual_rel": e["residual_rel"],
            "min_normal_force_N": self.min_normal_force,
            "lift_off_time_s": self.lift_off_time,
            "impact_loss_J": e["impact_loss_J"],
            "damping_loss_J": e["damping_loss_J"],
            "actuator_work_J": self.actuator_work[0],
            "actuator_net_work_J": self.actuator_work[1],
            **self.cost,
            "extra_tension_max_N": self.extra_tension_max,
        })

    @cached_property
    def extra_tension_max(self) -> float | None:
        """The largest tension of an extra cable [N] over the states the run recorded (each
        touchdown's before and after, and the time-series samples); None without extra cables."""
        if not self.config.spine.extra_cable:
            return None
        ev = self.raw.events
        ys = np.concatenate([ev[:, K.EV_Y_BEFORE_COLS], ev[:, K.EV_Y_AFTER_COLS], self.raw.out_y[:, :K.NY]])
        feet = np.concatenate([ev[:, K.EV_FEET_BEFORE_COLS], ev[:, K.EV_FEET_AFTER_COLS],
                               self.raw.out_feet])
        ts = np.concatenate([ev[:, K.EV_T], ev[:, K.EV_T], self.raw.out_times])
        if not len(ys):
            return None
        return float(K.observe_extra(np.ascontiguousarray(ts), np.ascontiguousarray(ys),
                                     np.ascontiguousarray(feet), self._packed())[0].max())

    def _packed(self) -> K.Packed:
        """The run's model vector (its own ground, as far as the run drew it)."""
        p0 = pack(self.config)
        if self.raw.model is not None:
            p0 = K.Packed(K.frozen(self.raw.model), p0.data)
        return p0

    @property
    def distance_m(self) -> float:
        """How far the hubs' midpoint went from the start to the end of the run, along the mean
        slope [m]."""
        y0, feet0 = self.start.reduced()
        feet1 = self.raw.data_final[K.D_FEET:K.D_FEET + 4]
        return distance(y0, feet0, self.raw.y_final, feet1, self.config)

    @cached_property
    def cost(self) -> dict[str, float | None]:
        """``cot`` and ``specific_resistance`` over the evaluation window (metrics.cost_of_transport);
        None unless the run walks and the window exists."""
        if self.outcome is not Outcome.WALKING:
            return {"cot": None, "specific_resistance": None}
        return cost_of_transport(self.raw.events, self.config)

    @cached_property
    def events(self) -> xr.Dataset:
        """One row per touchdown: time, wheel, direction, full state before and after, checks."""
        ev = self.raw.events
        n = len(ev)

        def full(col_y: slice, col_feet: slice) -> np.ndarray:
            out = np.zeros((n, 16))
            y = ev[:, col_y]
            f = ev[:, col_feet]
            out[:, [0, 1, 4, 5]] = f
            out[:, [2, 3, 6, 7]] = y[:, :4]
            out[:, [10, 11, 14, 15]] = y[:, 4:8]
            return out

        coords = {"event": np.arange(n), "coordinate": list(COORDS + RATES)}
        import xarray as xr

        ds = xr.Dataset(
            {
                "time": ("event", ev[:, K.EV_T], {"units": "s"}),
                "wheel": ("event", np.array(WHEELS)[ev[:, K.EV_WHEEL].astype(int)]),
                "direction": ("event", ev[:, K.EV_DIR].astype(int),
                              {"description": "+1 forward step, -1 backward"}),
                "state_before": (("event", "coordinate"), full(K.EV_Y_BEFORE_COLS, K.EV_FEET_BEFORE_COLS)),
                "state_after": (("event", "coordinate"), full(K.EV_Y_AFTER_COLS, K.EV_FEET_AFTER_COLS)),
                "kinetic_energy_loss": ("event", ev[:, K.EV_KE_LOSS], {"units": "J"}),
                "old_foot_normal_velocity": ("event", ev[:, K.EV_OLD_FOOT_VN],
                                             {"units": "m/s", "description": "> 0: it leaves"}),
                "impulse_normal": ("event", ev[:, K.EV_IMPULSE_N], {"units": "N s"}),
                "impulse_tangential": ("event", ev[:, K.EV_IMPULSE_T], {"units": "N s"}),
            },
            coords=coords,
        )
        return ds

    @cached_property
    def timeseries(self) -> xr.Dataset:
        """Angles, rates, hub and foot positions, tensions, ground forces, energies, actuator
        strokes, forces, powers and work over time."""
        raw = self.raw
        y, feet, t = raw.out_y, raw.out_feet, raw.out_times
        p0 = self._packed()  # the run's own ground (drawn as far as the run needed)
        obs = K.observe(t, y, feet, p0) if len(t) else np.zeros((0, K.N_OBS))
        work = raw.out_work
        n_work = len(self.config.actuation.driven_actuators)
        work_net = y[:, K.Y_WORK:K.Y_WORK + n_work].sum(axis=1)  # zeros without driven actuators
        if self.config.driven_extra_cables:
            work_net = work_net + y[:, K.Y_WORK + n_work]  # the driven extra cables' W_x
        # Impact losses accumulated up to each sample.
        ev_t = raw.events[:, K.EV_T]
        cum = np.concatenate([[0.0], np.cumsum(raw.events[:, K.EV_KE_LOSS])])
        impact = cum[np.searchsorted(ev_t, t, side="left")]
        total = obs[:, K.OBS_KINETIC] + obs[:, K.OBS_GRAVITY] + obs[:, K.OBS_ELASTIC]
        tw = ("time", "wheel")
        data = {
            "theta": (tw, y[:, [0, 2]]),
            "gamma": (tw, y[:, [1, 3]]),
            "dtheta": (tw, y[:, [4, 6]]),
            "dgamma": (tw, y[:, [5, 7]]),
            "hub_x": (tw, obs[:, [K.OBS_HUB, K.OBS_HUB + 2]]),
            "hub_z": (tw, obs[:, [K.OBS_HUB + 1, K.OBS_HUB + 3]]),
            "foot_x": (tw, feet[:, [0, 2]]),
            "foot_z": (tw, feet[:, [1, 3]]),
            "tension": (("time", "cable"), obs[:, K.OBS_TENSION:K.OBS_TENSION + 4]),
            "normal_force": (tw, obs[:, K.OBS_NORMAL:K.OBS_NORMAL + 2]),
            "tangential_force": (tw, obs[:, K.OBS_TANGENTIAL:K.OBS_TANGENTIAL + 2]),
            "kinetic_energy": ("time", obs[:, K.OBS_KINETIC]),
            "gravity_energy": ("time", obs[:, K.OBS_GRAVITY]),
            "elastic_energy": ("time", obs[:, K.OBS_ELASTIC]),
            "total_energy": ("time", total),
            "damping_loss": ("time", y[:, K.Y_DAMP]),
            "impact_loss": ("time", impact),
            "stroke": (("time", "cable"), obs[:, K.OBS_STROKE:K.OBS_STROKE + 4]),
            "stroke_rate": (("time", "cable"), obs[:, K.OBS_STROKE_RATE:K.OBS_STROKE_RATE + 4]),
            "actuator_force": (("time", "cable"), obs[:, K.OBS_TENSION:K.OBS_TENSION + 4]),
            "actuator_power": (("time", "cable"), obs[:, K.OBS_POWER:K.OBS_POWER + 4]),
            "actuator_work": ("time", work),
            "actuator_net_work": ("time", work_net),
            "hinge_torque": (tw, obs[:, K.OBS_TORQUE:K.OBS_TORQUE + 2]),
            "hinge_power": (tw, obs[:, K.OBS_HINGE_POWER:K.OBS_HINGE_POWER + 2]),
        }
        coords = {"time": ("time", t, {"units": "s"}), "wheel": list(WHEELS),
                  "cable": list(CABLES)}
        extra = self.config.spine.extra_cable
        if extra:
            seen = (K.observe_extra(np.ascontiguousarray(t), np.ascontiguousarray(y[:, :K.NY]),
                                    np.ascontiguousarray(feet), p0)
                    if len(t) else np.zeros((3, 0, len(extra))))
            for name, values in zip(EXTRA_UNITS, seen):  # tension, stroke, power
                data[name] = (("time", "extra_cable"), values)
            coords["extra_cable"] = [f"{c.from_}-{c.to}" for c in extra]
        import xarray as xr

        units = {**UNITS, **EXTRA_UNITS}
        ds = xr.Dataset({k: (dims, v, {"units": units[k]}) for k, (dims, v) in data.items()},
                        coords=coords)
        ds.attrs.update({k: _attr(v) for k, v in self.config.flat().items()})
        ds.attrs.update({f"summary_{k}": _attr(v) for k, v in self.summary().items()})
        return ds

    def to_netcdf(self, path) -> None:
        """Time series at the root group, events in group "events"."""
        self.timeseries.to_netcdf(path, engine="netcdf4")
        self.events.to_netcdf(path, mode="a", group="events", engine="netcdf4")

    def to_csv(self, path) -> None:
        """Time series as one flat table (one column per variable and wheel or cable)."""
        frame = {"time_s": self.timeseries["time"].values}
        for name, var in self.timeseries.data_vars.items():
            unit = {**UNITS, **EXTRA_UNITS}[name].replace("/", "_per_").replace(" ", "")
            if var.ndim == 1:
                frame[f"{name}_{unit}"] = var.values
            else:
                for j, label in enumerate(var[var.dims[1]].values):
                    frame[f"{name}_{label}_{unit}"] = var.values[:, j]
        header = ",".join(frame)
        np.savetxt(path, np.column_stack(list(frame.values())), delimiter=",", header=header,
                   comments="", fmt="%.10g")


def _attr(v: Any) -> Any:
    if v is None:
        return "none"
    if isinstance(v, (list, tuple)):  # the extra cables' records
        return json.dumps(v)
    if isinstance(v, bool):
        return int(v)
    return v


def resolve_config(walker: Walker | Config | None = None, spine: Spine | None = None,
                   run: Run | None = None, actuation: Actuation | None = None,
                   **params: Any) -> Config:
    """A checked Config from optional models and docs/model.md-named overrides."""
    if isinstance(walker, Config):
        base = walker
        if spine is not None or run is not None or actuation is not None:
            base = Config(walker=base.walker, spine=spine or base.spine,
                          actuation=actuation or base.actuation, run=run or base.run)
    else:
        base = Config(walker=walker or Walker(), spine=spine or Spine(),
                      actuation=actuation or Actuation(), run=run or Run())
    return make_config(base, **params)


def simulate(walker: Walker | Config | None = None, spine: Spine | None = None,
             run: Run | None = None, *, actuation: Actuation | None = None,
             state: State | None = None, **params: Any) -> Trajectory:
    """Simulate the walker (docs/model.md) and return its :class:`Trajectory`.

    With no arguments this is the paper's default run (Table I, alpha = 150 deg, kappa = 0.8,
    40 s from Eq. 22). Parameters can be given as models and/or by name (``simulate(k=200,
    alpha=140)``, ``simulate(controller="phase", A_bottom=0.005)``); ``actuation`` drives the
    cables (docs/model.md, "Actuated spine"); ``state`` starts the run from any stance state
    instead of Eq. 22.

    Raises :class:`ParameterError` (a ValueError) for bad parameters or start states.
    """
    config = resolve_config(walker, spine, run, actuation, **params)
    if state is None:
        w = config.walker
        if abs(w.phi) > w.alpha0:
            raise ParameterError(f"the paper's start (Eq. 22) stands both legs vertical, a stance "
                                 f"state only for |phi| <= pi/N = {w.alpha0:.4g} rad (phi = "
                                 f"{w.phi:g}); use more legs or pass a start state")
        start = rest_state(config)
    elif isinstance(state, State):
        start = state
    else:
        raise ParameterError("state must be a spinewalk.State")
    check_start(start, config)
    return closing_balance(Trajectory(config, start, run_kernel(config, start)))


def closing_balance(traj: Trajectory) -> Trajectory:
    """``traj``, or where its energy balance misses :data:`BALANCE_REL` of E(0) at the default
    tolerances or tighter, the same run integrated again with rtol and atol 10 times tighter (at
    most twice; the last one is returned, its tolerances in ``config.run``). A diverged run, or
    one at looser tolerances than the default (asked for speed), is returned as it is."""
    for _ in range(_RETRY_TOLERANCES):
        r = traj.config.run
        if (traj.outcome is Outcome.DIVERGED or r.rtol > _RETRY_ABOVE_RTOL
                or r.atol > _RETRY_ABOVE_RTOL
                or not abs(traj.energy_balance["residual_rel"]) > BALANCE_REL):
            return traj
        tighter = traj.config.replace(rtol=r.rtol / _RETRY_FACTOR, atol=r.atol / _RETRY_FACTOR)
        traj = Trajectory(tighter, traj.start, run_kernel(tighter, traj.start))
    return traj
