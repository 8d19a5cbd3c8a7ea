"""The Poincare return map ``P^n`` and its Jacobian (docs/gait.md, "The return map").

One evaluation is one compiled hybrid run (``_kernel.variational.flow_map``) from a section state
for n front steps. Its Jacobian comes from the variational equations integrated with the state,
with saltation matrices at the touchdowns and cable switches (:meth:`ReturnMap.linearize`, the
default), or by central finite differences (:func:`map_jacobian`, kept as a check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _kernel as K
from .._kernel import variational as V
from .._kernel.interrupt import call_deferring_sigint, redeliver_sigint
from ..metrics import forward_steps, poincare_states
from ..model.geometry import State
from ..model.outcomes import Cause, Outcome
from ..model.packing import pack
from ..model.params import Config, ParameterError
from ..simulate import kernel_options, max_steps
from .section import N_SECTION, Y_INDEX, GaitError, SectionState, section_state

# Simulated time allowed per front step in a map evaluation [s]; a step takes ~0.4 s, and a wheel
# that takes longer than Run.stall_time (5 s) has stalled anyway.
MAP_TIME_S = 5.0
# Relative finite-difference step of the Jacobian. Measured on the default walker (docs/gait.md):
# |J(h) - J(2h)| falls as h^2 (the map's third derivatives are large, ~1e4, through the touchdown
# times) down to h ~ 3e-6, below which integrator noise / h takes over. At h = 1e-5 it is 2e-7,
# and the multipliers change by only ~1e-8 between h and 2h.
FD_STEP = 1e-5
# The rear wheel may sit this far below its stance range on the section [rad]: it has then landed
# "virtually" before the section (its leg behind dips under the ground line, which the model does
# not see). The section border rule puts a rear touchdown that comes within this angle after the
# front's there (docs/gait.md, "Simultaneous touchdowns"), so the map is continuous across it.
STANCE_EXTENSION = 1e-3  # rad
# A state that returns with the gap changed by more than this [m] took a different number of rear
# and front steps (the change is then a multiple of the step length, ~0.38 m by default).
GAP_TOL = 1e-6
JACOBIANS = ("variational", "fd")
"""How a Jacobian of the map is computed: the variational equations with saltation matrices
(exact up to the integration error), or central finite differences with step ``fd_step``."""
# The variational Jacobian's error estimate: the change when recomputed with tolerances this
# many times tighter (DOP853 at rtol = atol = 1e-12 is still far from rounding).
TIGHTER = 100.0


def unlocated_switches(config: Config) -> list[str]:
    """The extra cables whose tension-only law switches are not located (docs/model.md, "General
    spine"): their slack/taut switches carry no saltation, so the variational Jacobian misses
    their jumps and only central differences give the map's Jacobian. Their names, FROM-TO."""
    s = config.spine
    return [f"{c.from_}-{c.to}" for c, law in zip(s.extra_cable, s.extra_laws)
            if law.law == "tension_only"]


def jacobian_method(config: Config, method: str) -> str:
    """``method``, or "fd" where it is "variational" and :func:`unlocated_switches` has a
    cable: the Jacobian a cycle of ``config`` can have exactly."""
    return "fd" if method == "variational" and unlocated_switches(config) else method


def _cause_text(code: int) -> str:
    """The message of a kernel cause code (the border rule's own codes have none)."""
    try:
        return Cause(code).message
    except ValueError:
        return f"cause {code}"


@dataclass(frozen=True)
class MapStep:
    """One evaluation of ``P^n``: where it lands, how long it took, and what happened on the way."""

    z_next: np.ndarray  # section coordinates after n front steps
    time_s: float  # duration of the n steps [s]
    orbit: np.ndarray  # (n, 7): section coordinates after each of the n front steps
    min_normal_force_N: float  # smallest stance normal force on the way [N] (< 0: lift-off)
    border_rule: bool = False  # the last rear touchdown came right after the front's (see module)
    unlocated_switches: int = 0  # chattering cable switches whose saltation Phi misses


def check_autonomous(config: Config) -> None:
    """ParameterError for a walker that has no return map: one clocked by time (the sine
    controller), or one on rough ground (its steps depend on where its feet land, so it has no
    limit cycle; the gait sensitivity norm measures its response to the ground instead)."""
    t = config.terrain
    if t.rough:
        what = (f"terrain_file = {t.terrain_file}" if t.terrain_file is not None
                else f"terrain = {t.terrain}, terrain_sigma = {t.terrain_sigma:g}")
        raise ParameterError(f"the gait analysis finds the walker's limit cycle on the plain "
                             f"slope, and this walker is on rough ground ({what}), where each "
                             f"step depends on where its feet land; set terrain_sigma = 0 and no "
                             f"terrain_file (the gait sensitivity norm of spinewalk gait measures "
                             f"the cycle's response to the ground; docs/model.md, Stochastic "
                             f"stability)")
    if config.actuation.controller == "sine" and config.driven:
        raise ParameterError("the sine controller is clocked by time, so the walker is not "
                             "autonomous and has no return map; use controller = phase, "
                             "clocked by the front wheel (docs/model.md, Actuated spine)")


class ReturnMap:
    """``P^n``: the state right after the front wheel's n-th next forward touchdown.

    ``config``'s walker, spine, actuators and tolerances are used; at most ``period *
    map_time_s`` seconds are simulated. An actuated walker's map is that of its phase controller
    after the ramp-in (``t_ramp`` is set to 0: the map is autonomous); the sine controller, clocked
    by time, has none (ParameterError). ``memory`` (from, then to: 2 x layout.N_FB
    corrections) is a feedback controller's over the step (period 1; docs/model.md, "Feedback
    controllers"; ``spinewalk.control``). Calling it gives ``P^n(z)``; :meth:`step` the whole
    :class:`MapStep`; :meth:`linearize` the step and the exact 7x7 Jacobian.
    """

    def __init__(self, config: Config, gap: float, period: int = 1,
                 map_time_s: float = MAP_TIME_S, memory: np.ndarray | None = None):
        if period < 1:
            raise ParameterError(f"period must be >= 1; got {period}")
        check_autonomous(config)
        self.base_config = config
        # The map is the walker's after the ramp-in (which only starts a run): t_ramp = 0.
        self.config = config.replace(t_end=period * map_time_s, output_rate=0.0, t_ramp=0.0)
        self.gap = float(gap)
        self.period = int(period)
        self.n_evaluations = 0
        self.n_jacobians = 0
        self._p = pack(self.config)
        if memory is not None:  # a feedback controller's step: its corrections' (from, to)
            memory = np.asarray(memory, dtype=float)
            if period != 1:
                raise ParameterError("a controller's memory is that of one step: period 1")
            if memory.shape != (2 * K.N_FB,):
                raise ParameterError(f"a controller's memory is {2 * K.N_FB} corrections "
                                     f"(from, then to); got {memory.size}")
            data = self._p.data.copy()
            data[K.D_FB_FROM:K.D_FB_FROM + K.N_FB] = memory[:K.N_FB]
            data[K.D_FB_TO:K.D_FB_TO + K.N_FB] = memory[K.N_FB:]
            data[K.D_FB_CLOCK] = K.memory_mode(data, K.FB_PHASE)
            self._p = K.Packed(self._p.model, data)
        w = config.walker
        self._stance = (w.phi - w.alpha0, w.phi + w.alpha0)

    def state(self, z: np.ndarray) -> State:
        return section_state(z, self.gap, self.config)

    def _run(self, z: np.ndarray, with_jacobian: bool, tighter: float = 1.0):
        z = np.asarray(z, dtype=float)
        if not np.all(np.isfinite(z)):
            raise GaitError("the return map is undefined at a non-finite state")
        lo, hi = self._stance
        if not lo - STANCE_EXTENSION <= z[0] <= hi:
            where = ("past its touchdown: it would land with the front wheel" if z[0] > hi
                     else "behind its stance range")
            raise GaitError(f"theta_r = {z[0]:.6g} rad is outside the rear wheel's stance range "
                            f"[{lo:.6g}, {hi:.6g}] on the section, {where}", border=True)
        self.n_evaluations += 1
        r = self.config.run
        y0, feet = self.state(z).reduced()
        res, late_interrupts = call_deferring_sigint(
            V.flow_map, self._p, feet, y0, with_jacobian, self.period, r.t_end,
            kernel_options(r, max_steps(r.t_end), tighter), r.stop_on_lift_off, STANCE_EXTENSION,
            int(200 * r.t_end) + 64)
        outcome, cause, t_final = res.outcome, res.cause, res.t_final
        if cause == Cause.INTERRUPTED or late_interrupts:
            redeliver_sigint()
        events = res.events[:res.n_events]
        end = SectionState.from_reduced(res.y_final, res.feet_final, self.config)
        if outcome != K.WALKING or cause not in (K.EndCause.FRONT_STEPS,
                                                 K.EndCause.NO_REAR_TOUCHDOWN):
            what = Outcome.from_code(outcome).value if outcome != K.WALKING else "did not step"
            if with_jacobian and cause == K.EndCause.SOLVER:
                try:
                    self._run(z, False)
                except GaitError:
                    pass
                else:
                    raise GaitError(
                        f"the variational equations could not be integrated here (the map "
                        f"itself is defined; {Cause.SOLVER_FAILURE.message} at t = {t_final:.4g} s, e.g. a "
                        f"tension-only cable sliding along its slack/taut switch); "
                        f"jacobian='fd' computes the Jacobian by finite differences instead")
            raise GaitError(f"the return map is undefined here: the walker {what} "
                            f"({_cause_text(cause)}) at t = {t_final:.4g} s, "
                            f"before its front wheel's step {self.period}")
        if abs(end.gap_m - self.gap) > GAP_TOL:
            rear = len(forward_steps(events, K.REAR))
            shift = (end.gap_m - self.gap) / self.config.walker.step_length
            border = abs(abs(shift) - 1.0) < 1e-6
            raise GaitError(f"the return map leaves the cycle's family here: the rear wheel took "
                            f"{rear} steps while the front took {self.period}, changing the foot "
                            f"gap from {self.gap:.6g} m to {end.gap_m:.6g} m"
                            + (" (its touchdown crossed the front one's)" if border else ""),
                            border=border)
        if cause == K.EndCause.NO_REAR_TOUCHDOWN:  # the rear landed, but the flow back missed the section
            raise GaitError(f"the return map is undefined here: after the rear wheel's touchdown "
                            f"at t = {t_final:.6g} s, just after the front's, the flow back to the "
                            f"section did not reach it", border=True)
        orbit = poincare_states(events, self.config)[:, :N_SECTION].copy()
        orbit[-1] = end.z
        g = float(min(res.g_min[K.G_LIFT_R], res.g_min[K.G_LIFT_F]))
        step = MapStep(end.z, float(t_final), orbit, g, bool(res.extended), int(res.n_unlocated))
        return step, res.Phi[np.ix_(Y_INDEX, Y_INDEX)].copy()

    def step(self, z: np.ndarray) -> MapStep:
        """Evaluate the map at z; raises GaitError where it is undefined."""
        return self._run(z, False)[0]

    def linearize(self, z: np.ndarray, tighter: float = 1.0) -> tuple[MapStep, np.ndarray]:
        """(step, DP^n at z) from the variational equations (``_kernel.variational``); with
        ``tighter`` > 1 the integration tolerances are divided by it (an error estimate).
        ParameterError for a walker with a tension-only extra cable (:func:`unlocated_switches`):
        its exact Jacobian is not available, central differences are (:meth:`jacobian`, "fd")."""
        unlocated = unlocated_switches(self.config)
        if unlocated:
            raise ParameterError(f"the exact (variational) Jacobian does not cover the "
                                 f"tension-only extra cable {unlocated[0]}: its switches are not "
                                 f"located, so they carry no saltation; use central differences "
                                 f"(jacobian='fd', --jacobian fd) or a linear law for it "
                                 f"(docs/model.md, General spine)")
        self.n_jacobians += 1
        return self._run(z, True, tighter)

    def jacobian(self, z: np.ndarray, method: str = "variational", h: float = FD_STEP):
        """DP^n at z by ``method`` (one of JACOBIANS)."""
        if method == "variational":
            return self.linearize(z)[1]
        if method == "fd":
            return map_jacobian(self, z, h)
        raise ParameterError(f"unknown Jacobian method '{method}' (known: {', '.join(JACOBIANS)})")

    def __call__(self, z: np.ndarray) -> np.ndarray:
        return self.step(z).z_next


def fd_steps(z: np.ndarray, h: float) -> np.ndarray:
    """Per-coordinate finite-difference steps: h relative to the coordinate, at least h absolute."""
    return h * np.maximum(1.0, np.abs(z))


def map_jacobian(f, z: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    """Jacobian of ``f`` at ``z`` by central differences, column j with step fd_steps(z, h)[j]."""
    z = np.asarray(z, dtype=float)
    steps = fd_steps(z, h)
    cols = []
    for j, hj in enumerate(steps):
        e = np.zeros_like(z)
        e[j] = hj
        cols.append((np.asarray(f(z + e)) - np.asarray(f(z - e))) / (2 * hj))
    return np.column_stack(cols)
