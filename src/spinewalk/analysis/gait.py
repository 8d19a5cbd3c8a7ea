"""Poincare return map, limit cycles, Floquet multipliers and their continuation (MODEL.md).

The section
-----------
The section is the front wheel's forward touchdown, taken right after its impact (reset applied),
where ``theta_f = phi - pi/N``. A state on it is given by the seven free coordinates
:data:`SECTION_COORDS` and the **foot gap** (the distance along the slope from the rear foot to
the front foot). MODEL.md, "Facts useful for the analysis": the gap is conserved by the return map
whenever both wheels step equally often (a multiplier exactly 1), so it is a *parameter* of a
cycle, not a coordinate of the section. A map evaluation where the rear wheel takes a different
number of steps than the front one changes the gap by a step length and leaves the cycle's family;
it is reported as an error, never silently accepted. The dynamics do not depend on where along the
slope the walker is, so the rear foot is put at the origin.

What is computed, and how
-------------------------
- :class:`ReturnMap`: ``P^n``, n iterates of the return map, one compiled hybrid run
  (``simulate.run_kernel`` with ``stop_after_front_steps=n``).
- :func:`map_jacobian`: its 7x7 Jacobian by central finite differences with relative step ``h``
  (``FD_STEP``); the error estimate is the largest entry of ``|J(h) - J(2h)|`` (for a smooth map
  the truncation error of J(h) is a third of it; where integrator noise dominates it shows that
  too).
- :func:`limit_cycle`: Newton shooting on ``P^n(z) - z = 0`` from a simulated guess, the Jacobian
  recomputed at every iterate (so convergence is quadratic; the residual of each iterate is kept
  in :attr:`LimitCycle.newton_residuals`). The Newton step is the minimum-norm least-squares step
  (SVD, cut-off ``RCOND``), which also works where the fixed point is not isolated (the decoupled
  rimless-wheel limit below).
- Floquet multipliers: the eigenvalues of ``DP^n`` at the fixed point; their error is the largest
  change of a multiplier between the Jacobians with steps h and 2h.
- :func:`continuation`: pseudo-arclength continuation of a cycle in one parameter, through folds,
  with fold (+1), period-doubling (-1) and Neimark-Sacker (complex pair) detection and branch
  switching at a period doubling.
- :func:`brute_force`: the brute-force bifurcation diagram (section values of the last steps of
  plain runs from the rest shape, paper Fig. 8).

Section borders
---------------
Where the rear wheel's touchdown meets the front one's, the same cycle's section coordinates jump
(the gap by a step length, theta_r across its whole range) and the map is only piecewise smooth
(the two impacts change order). :class:`GaitError` marks such failures (``border``);
:func:`continuation` steps across them or reports a border collision.

Structurally neutral multipliers
--------------------------------
With the gap removed, the walker's map has no multiplier that is 1 for a structural reason, and
``stable`` means all seven multipliers inside the unit circle. The exception is a decoupled walker
(``k = c = 0``): the two halves are then independent, and the rear wheel's phase along its own
cycle is neutral (one multiplier 1). If in addition ``l_c = 0`` the rods feel no torque at all:
each rod's angle and rate are constants of motion (four more multipliers 1, in 2x2 Jordan blocks).
These are marked in :attr:`LimitCycle.neutral` and left out of ``stable``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import _kernel as K
from ..metrics import forward_steps, poincare_states
from ..model.geometry import State, along_slope, rest_state
from ..model.params import Config, ParameterError, as_config

SECTION_COORDS = ("theta_r", "gamma_r", "gamma_f", "dtheta_r", "dgamma_r", "dtheta_f", "dgamma_f")
N_SECTION = len(SECTION_COORDS)

# Simulated time allowed per front step in a map evaluation [s]; a step takes ~0.4 s, and a wheel
# that takes longer than Run.stall_time (5 s) has stalled anyway.
MAP_TIME_S = 5.0
# Relative finite-difference step of the Jacobian. Measured on the default walker (docs/gait.md):
# |J(h) - J(2h)| falls as h^2 (the map's third derivatives are large, ~1e4, through the touchdown
# times) down to h ~ 3e-6, below which integrator noise / h takes over. At h = 1e-5 it is 2e-7,
# and the multipliers change by only ~1e-8 between h and 2h.
FD_STEP = 1e-5
# The map is evaluated a little below the rear's stance range (its leg behind then dips under the
# ground line, which the model does not see): the flow is smooth there, so finite differences
# at a cycle whose rear wheel has just landed still work. Above the range the rear would miss
# its touchdown, so there is no extension.
STANCE_EXTENSION = 1e-3  # rad
# Newton stops when the largest residual |P^n(z) - z| is below this [rad, rad/s]: well above the
# noise floor of a map evaluation at the default rtol = atol = 1e-10 (converged residuals reach
# 1e-12 to 1e-13), far below anything that matters for a gait.
NEWTON_TOL = 1e-9
NEWTON_MAX_ITER = 25
# Singular values of DP - I below RCOND times the largest are treated as zero in the Newton step:
# structurally neutral directions come out at the Jacobian's error (~1e-8), genuine ones
# (1 - multiplier) are far larger except next to a fold, where the min-norm step still converges.
RCOND = 1e-7
# A state that returns with the gap changed by more than this [m] took a different number of rear
# and front steps (the change is then a multiple of the step length, ~0.38 m by default).
GAP_TOL = 1e-6
# A multiplier marked structurally neutral must lie this close to 1 (Jordan blocks of size 2
# split by ~sqrt(noise), ~1e-5).
NEUTRAL_TOL = 1e-3


class GaitError(ParameterError):
    """A limit cycle or continuation that cannot be computed: the guess does not walk, the return
    map is undefined (the walker fails, or the wheels step unequally), or Newton does not converge.
    A ParameterError, so the command line reports it and exits with code 2.

    ``border`` is True when the map failed because the rear wheel's touchdown crossed the section
    (it now lands just before the front one, or just after where it landed before): the cycle
    itself goes on, described on the section with the gap one step length different.
    """

    def __init__(self, message: str, border: bool = False):
        super().__init__(message)
        self.border = border


# ---- section <-> state -------------------------------------------------------------------------


def section_state(z: Sequence[float], gap: float, config: Config) -> State:
    """The full state on the section: rear foot at the origin, front foot ``gap`` m down the
    slope, ``theta_f = phi - pi/N``, the seven free coordinates ``z`` (SECTION_COORDS)."""
    z = np.asarray(z, dtype=float)
    if z.shape != (N_SECTION,):
        raise ParameterError(f"a section state has {N_SECTION} coordinates "
                             f"({', '.join(SECTION_COORDS)}); got {z.size}")
    w = config.walker
    q = np.array([0.0, 0.0, z[0], z[1], gap * math.cos(w.phi), -gap * math.sin(w.phi),
                  w.phi - w.alpha0, z[2]])
    qd = np.array([0.0, 0.0, z[3], z[4], 0.0, 0.0, z[5], z[6]])
    return State(q, qd)


def section_of(state: State, config: Config) -> tuple[np.ndarray, float]:
    """(z, gap) of a state on the section (``theta_f = phi - pi/N``, e.g. right after a front
    touchdown). Raises ParameterError for a state off the section."""
    w = config.walker
    if abs(state.q[6] - (w.phi - w.alpha0)) > 1e-9:
        raise ParameterError(f"state is not on the section: theta_f = {state.q[6]:.12g}, the "
                             f"section has theta_f = phi - pi/N = {w.phi - w.alpha0:.12g}")
    q, qd = state.q, state.qdot
    gap = along_slope(q[4] - q[0], q[5] - q[1], w.phi)
    return np.array([q[2], q[3], q[7], qd[2], qd[3], qd[6], qd[7]]), float(gap)


def rest_gap(config: Config) -> float:
    """Foot gap of the paper's start state (Eq. 22) along the slope, 2 d sin(alpha/2) [m]."""
    return 2 * config.d * math.sin(math.radians(config.spine.alpha) / 2)


def gap_in_steps(gap: float, config: Config) -> float:
    """(gap - rest gap) / step length: an integer for cycles reached from the rest shape."""
    return (gap - rest_gap(config)) / config.walker.step_length


# ---- parameters of a continuation --------------------------------------------------------------

CONTINUABLE = ("m", "I", "R", "L", "m_l", "l_c", "I_l", "g", "phi", "alpha", "kappa", "a", "k",
               "c", "mass_ratio")
"""Parameters a cycle can be continued in. ``mass_ratio`` is the paper's "proportion of leg weight
to spine weight" (Fig. 8), m / m_l: it is varied through m_l with m fixed (the rod's inertia
follows m_l when I_l is left at its uniform-rod default)."""


def param_value(config: Config, name: str) -> float:
    """The current value of a continuation parameter (MODEL.md name or ``mass_ratio``)."""
    if name == "mass_ratio":
        return config.walker.m / config.walker.m_l
    if name not in CONTINUABLE:
        raise ParameterError(f"cannot continue in '{name}' (known: {', '.join(CONTINUABLE)})")
    return float(config.flat()[name])


def with_param(config: Config, name: str, value: float) -> Config:
    """A checked Config with one continuation parameter set."""
    if name == "mass_ratio":
        if not value > 0:
            raise ParameterError(f"mass_ratio = m / m_l must be > 0; got {value}")
        return config.replace(m_l=config.walker.m / value)
    if name not in CONTINUABLE:
        raise ParameterError(f"cannot continue in '{name}' (known: {', '.join(CONTINUABLE)})")
    return config.replace(**{name: float(value)})


# ---- the return map ----------------------------------------------------------------------------


@dataclass(frozen=True)
class MapStep:
    """One evaluation of ``P^n``: where it lands, how long it took, and what happened on the way."""

    z_next: np.ndarray  # section coordinates after n front steps
    time_s: float  # duration of the n steps [s]
    orbit: np.ndarray  # (n, 7): section coordinates after each of the n front steps
    min_normal_force_N: float  # smallest stance normal force on the way [N] (< 0: lift-off)


class ReturnMap:
    """``P^n``: the state right after the front wheel's n-th next forward touchdown.

    ``config``'s walker, spine and tolerances are used; its t_end and output rate are replaced
    (``period * map_time_s`` seconds, events only). Each call is one compiled hybrid run.
    """

    def __init__(self, config: Config, gap: float, period: int = 1,
                 map_time_s: float = MAP_TIME_S):
        if period < 1:
            raise ParameterError(f"period must be >= 1; got {period}")
        self.base_config = config
        self.config = config.replace(t_end=period * map_time_s, output_rate=0.0)
        self.gap = float(gap)
        self.period = int(period)
        self.n_evaluations = 0
        w = config.walker
        self._stance = (w.phi - w.alpha0, w.phi + w.alpha0)

    def state(self, z: np.ndarray) -> State:
        return section_state(z, self.gap, self.config)

    def step(self, z: np.ndarray) -> MapStep:
        """Evaluate the map at z; raises GaitError where it is undefined."""
        from ..simulate import _CAUSES, _OUTCOMES, run_kernel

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
        run = run_kernel(self.config, self.state(z), stop_after_front_steps=self.period)
        if run.outcome != K.WALKING or run.cause != -4:
            what = (_OUTCOMES[run.outcome].value if run.outcome != K.WALKING
                    else "did not step")
            raise GaitError(f"the return map is undefined here: the walker {what} "
                            f"({_CAUSES.get(run.cause, run.cause)}) at t = {run.t_final:.4g} s, "
                            f"before its front wheel's step {self.period}")
        sec = poincare_states(run.events, self.config)
        gap_next = sec[-1, 7]
        if abs(gap_next - self.gap) > GAP_TOL:
            rear = len(forward_steps(run.events, 0))
            shift = (gap_next - self.gap) / self.config.walker.step_length
            border = abs(abs(shift) - 1.0) < 1e-6
            raise GaitError(f"the return map leaves the cycle's family here: the rear wheel took "
                            f"{rear} steps while the front took {self.period}, changing the foot "
                            f"gap from {self.gap:.6g} m to {gap_next:.6g} m"
                            + (" (its touchdown crossed the front one's)" if border else ""),
                            border=border)
        g_min = float(min(run.g_min[K.G_LIFT_R], run.g_min[K.G_LIFT_F]))
        return MapStep(sec[-1, :N_SECTION].copy(), run.t_final, sec[:, :N_SECTION].copy(), g_min)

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


def match_eigenvalues(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a_i - b_pi(i)| for the pairing pi that minimises the total distance."""
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(len(a))
    out[rows] = cost[rows, cols]
    return out


def sort_multipliers(mu: np.ndarray, vectors: np.ndarray | None = None):
    """Multipliers by decreasing modulus (then by angle), eigenvectors in the same order."""
    order = np.lexsort((-np.angle(mu), -np.round(np.abs(mu), 12)))
    return (mu[order], None if vectors is None else vectors[:, order])


def neutral_count(config: Config) -> int:
    """Multipliers that are exactly 1 for a structural reason (see the module doc)."""
    w, s = config.walker, config.spine
    if s.k == 0 and s.c == 0:
        return 5 if w.lc == 0 else 1
    return 0


def neutral_mask(mu: np.ndarray, count: int) -> np.ndarray:
    """Mark the ``count`` multipliers closest to 1 as neutral."""
    mask = np.zeros(len(mu), dtype=bool)
    if count:
        mask[np.argsort(np.abs(mu - 1.0))[:count]] = True
    return mask


# ---- limit cycles ------------------------------------------------------------------------------


@dataclass(frozen=True)
class LimitCycle:
    """A period-n cycle of the walker: a fixed point of ``P^n`` and its Floquet multipliers."""

    config: Config
    period: int
    gap_m: float  # the foot gap, a parameter of the cycle [m]
    fixed_point: np.ndarray  # section coordinates (SECTION_COORDS)
    orbit: np.ndarray  # (n, 7): the n section states of the cycle, the fixed point first
    cycle_time_s: float  # duration of the n steps [s]
    jacobian: np.ndarray  # DP^n at the fixed point (7x7)
    jacobian_error: float  # max |J(h) - J(2h)|
    multipliers: np.ndarray  # complex, by decreasing modulus
    eigenvectors: np.ndarray  # columns, same order
    multiplier_error: float  # max change of a multiplier between steps h and 2h
    neutral: np.ndarray  # bool: structurally neutral multipliers (left out of `stable`)
    newton_residuals: tuple[float, ...]  # max |P^n(z) - z| at each Newton iterate
    fd_step: float
    n_map_evaluations: int
    min_normal_force_N: float  # smallest stance normal force over the cycle (< 0: lift-off)
    elapsed_s: float = 0.0

    @property
    def stable(self) -> bool:
        """All multipliers except the structurally neutral ones strictly inside the unit circle."""
        return bool(self.spectral_radius < 1.0)

    @property
    def spectral_radius(self) -> float:
        """Largest modulus of a multiplier that is not structurally neutral."""
        mu = self.multipliers[~self.neutral]
        return float(np.max(np.abs(mu))) if len(mu) else 0.0

    @property
    def step_period_s(self) -> float:
        return self.cycle_time_s / self.period

    @property
    def speed_mps(self) -> float:
        """Mean speed along the slope of the hubs' midpoint over the cycle [m/s]: both wheels
        advance n step lengths in one cycle (MODEL.md's walking speed on the cycle)."""
        return self.period * self.config.walker.step_length / self.cycle_time_s

    @property
    def minimal_period(self) -> int:
        """Smallest m dividing n with the orbit repeating every m steps (a period-2 search can
        land on a period-1 cycle)."""
        for m in range(1, self.period + 1):
            if self.period % m == 0 and np.max(np.abs(
                    np.roll(self.orbit, m, axis=0) - self.orbit)) < 1e3 * NEWTON_TOL:
                return m
        return self.period

    @property
    def state(self) -> State:
        """The full state at the fixed point (e.g. to start ``simulate(state=...)``)."""
        return section_state(self.fixed_point, self.gap_m, self.config)

    @property
    def named_fixed_point(self) -> dict[str, float]:
        return {**dict(zip(SECTION_COORDS, map(float, self.fixed_point))),
                "theta_f": self.config.walker.phi - self.config.walker.alpha0,
                "gap_m": self.gap_m}

    @property
    def method(self) -> str:
        return (f"eigenvalues of the {N_SECTION}x{N_SECTION} Jacobian of P^{self.period} (the "
                f"return map at the front touchdown, gap held) by central finite differences, "
                f"relative step {self.fd_step:g}; error = largest change of a multiplier with "
                f"step {2 * self.fd_step:g}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (``spinewalk gait --json``)."""
        return {
            "period": self.period,
            "minimal_period": self.minimal_period,
            "fixed_point": self.named_fixed_point,
            "gap_m": self.gap_m,
            "gap_steps": gap_in_steps(self.gap_m, self.config),
            "step_period_s": self.step_period_s,
            "cycle_time_s": self.cycle_time_s,
            "speed_mps": self.speed_mps,
            "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
            "multiplier_moduli": [float(abs(m)) for m in self.multipliers],
            "neutral": [bool(x) for x in self.neutral],
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "multiplier_error": self.multiplier_error,
            "jacobian_error": self.jacobian_error,
            "method": self.method,
            "newton_residuals": list(self.newton_residuals),
            "newton_iterations": len(self.newton_residuals) - 1,
            "n_map_evaluations": self.n_map_evaluations,
            "min_normal_force_N": self.min_normal_force_N,
            "lifted_off": self.min_normal_force_N < 0,
            "elapsed_s": self.elapsed_s,
        }


def simulated_guess(config: Config, start: State | None = None) -> tuple[np.ndarray, float]:
    """(z, gap) of the last front touchdown of a plain run (config.run.t_end, from the rest shape
    or ``start``). Raises GaitError when that run does not walk."""
    from ..simulate import simulate

    traj = simulate(config.replace(output_rate=0.0), state=start)
    if traj.outcome.value != "walking":
        raise GaitError(f"the guess does not walk: the run from the "
                        f"{'given state' if start is not None else 'rest shape (Eq. 22)'} "
                        f"{traj.outcome.value} at t = {traj.t_final:.4g} s ({traj.cause}); "
                        f"give a guess near a cycle, or other parameters")
    sec = traj.poincare()
    if len(sec) < 2:
        raise GaitError(f"the guess run took {len(sec)} front steps in {config.run.t_end:g} s; "
                        f"too few to start from")
    return sec[-1, :N_SECTION].copy(), float(sec[-1, 7])


def newton(f, z0: np.ndarray, *, tol: float = NEWTON_TOL, max_iter: int = NEWTON_MAX_ITER,
           h: float = FD_STEP) -> tuple[np.ndarray, list[float], np.ndarray]:
    """Newton's method for ``f(z) = z`` with the finite-difference Jacobian at every iterate and a
    backtracking line search. Returns (z, residuals, Jacobian at the last iterate)."""
    z = np.asarray(z0, dtype=float).copy()
    r = f(z) - z
    residuals = [float(np.max(np.abs(r)))]
    eye = np.eye(len(z))
    J = None
    for _ in range(max_iter):
        if residuals[-1] <= tol:
            return z, residuals, J
        J = map_jacobian(f, z, h)
        dz = np.linalg.lstsq(J - eye, -r, rcond=RCOND)[0]
        lam = 1.0
        while True:
            trial = z + lam * dz
            try:
                r_trial = f(trial) - trial
                res = float(np.max(np.abs(r_trial)))
            except GaitError:
                res = math.inf
            if res < residuals[-1] or res <= tol:
                break
            lam *= 0.5
            if lam < 1 / 64:
                raise GaitError(f"Newton did not converge: no step along the Newton direction "
                                f"reduces the residual {residuals[-1]:.3e} (residuals so far: "
                                f"{', '.join(f'{x:.2e}' for x in residuals)}); the guess is too "
                                f"far from a cycle, or the cycle is at a fold")
        z, r = trial, r_trial
        residuals.append(res)
    if residuals[-1] <= tol:
        return z, residuals, J
    raise GaitError(f"Newton did not converge in {max_iter} iterations (residuals: "
                    f"{', '.join(f'{x:.2e}' for x in residuals)}; tolerance {tol:g})")


def floquet(f, z: np.ndarray, h: float = FD_STEP, n_neutral: int = 0):
    """Multipliers at a fixed point of f: (J(h), |J(h)-J(2h)|max, multipliers, eigenvectors,
    multiplier error, neutral mask)."""
    J = map_jacobian(f, z, h)
    J2 = map_jacobian(f, z, 2 * h)
    mu, vec = np.linalg.eig(J)
    mu, vec = sort_multipliers(mu, vec)
    mu2 = np.linalg.eigvals(J2)
    err = float(np.max(match_eigenvalues(mu, mu2)))
    return J, float(np.max(np.abs(J - J2))), mu, vec, err, neutral_mask(mu, n_neutral)


def limit_cycle(config: Config | Mapping[str, Any] | None = None, period: int = 1, *,
                guess: State | LimitCycle | tuple[Sequence[float], float] | None = None,
                tol: float = NEWTON_TOL, max_iter: int = NEWTON_MAX_ITER, fd_step: float = FD_STEP,
                map_time_s: float = MAP_TIME_S, **params: Any) -> LimitCycle:
    """The period-``period`` limit cycle near a guess, with its Floquet multipliers.

    ``config``: a Config, a dict of MODEL.md parameters, or None (defaults), with ``params``
    overriding by name. ``guess``: None (simulate ``config.run.t_end`` seconds from the rest shape
    and start from its last front touchdown), a start State to simulate from, a LimitCycle, or
    ``(z, gap)`` on the section. Newton shooting then solves ``P^n(z) = z``; it converges to
    unstable cycles as well, which plain simulation never shows.

    Raises :class:`GaitError` (a ParameterError) when the guess does not walk or Newton fails.
    """
    t0 = time.perf_counter()
    config = as_config(config, params)
    if isinstance(guess, LimitCycle):
        z0, gap = guess.fixed_point, guess.gap_m
    elif isinstance(guess, tuple):
        z0, gap = np.asarray(guess[0], dtype=float), float(guess[1])
    elif guess is None or isinstance(guess, State):
        z0, gap = simulated_guess(config, guess)
    else:
        raise ParameterError("guess must be None, a State, a LimitCycle or (z, gap)")
    rmap = ReturnMap(config, gap, period, map_time_s)
    z, residuals, _ = newton(rmap, z0, tol=tol, max_iter=max_iter, h=fd_step)
    return _cycle_at(rmap, z, residuals, fd_step, t0)


def _cycle_at(rmap: ReturnMap, z: np.ndarray, residuals, fd_step: float, t0: float) -> LimitCycle:
    step = rmap.step(z)
    J, jerr, mu, vec, merr, neutral = floquet(rmap, z, fd_step, neutral_count(rmap.config))
    # orbit[0] is the fixed point itself, then the states after each following front step.
    orbit = np.vstack([z[None, :], step.orbit[:-1]])
    return LimitCycle(rmap.base_config, rmap.period, rmap.gap, z.copy(), orbit, step.time_s, J,
                      jerr, mu, vec, merr, neutral, tuple(residuals), fd_step,
                      rmap.n_evaluations, step.min_normal_force_N, time.perf_counter() - t0)


# ---- continuation ------------------------------------------------------------------------------

# Corrector: converged when the largest residual is below this [rad, rad/s] and the last step was
# small; iterations beyond CORRECTOR_MAX_ITER count as a failure (the step is then halved).
CORRECTOR_TOL = 1e-9
CORRECTOR_MAX_ITER = 10
# A step is retried with half the length when successive tangents turn by more than this, so
# that folds are resolved by several points.
MAX_TURN_DEG = 20.0
# Across a section border, the cycle found must have its rear wheel this close [rad] to the
# border to count as the continuation of the branch.
BORDER_REACH = 0.02
# Test functions are located by secant iterations along the arc to this fraction of the step.
LOCATE_TOL = 1e-6
LOCATE_MAX_ITER = 12

KINDS = ("fold", "period_doubling", "neimark_sacker", "branch_point", "border",
         "border_collision")


def test_functions(mu: np.ndarray) -> np.ndarray:
    """(det(J - I), det(J + I), prod_{i<j}(mu_i mu_j - 1)) from the multipliers of J.

    Each is real and smooth along a branch; the first changes sign where a real multiplier
    crosses +1 (fold or branch point), the second where one crosses -1 (period doubling), the
    third where a complex pair crosses the unit circle (Neimark-Sacker) or two real multipliers
    pass through mu_i mu_j = 1 (a neutral saddle, not a bifurcation: filtered out).
    """
    fold = np.prod(mu - 1.0).real
    pd = np.prod(mu + 1.0).real
    i, j = np.triu_indices(len(mu), 1)
    ns = np.prod(mu[i] * mu[j] - 1.0).real
    return np.array([fold, pd, ns])


@dataclass(frozen=True)
class Bifurcation:
    """A bifurcation point on a branch, located by the zero of its test function."""

    kind: str  # one of KINDS ("border", "border_collision": see continuation)
    param: str
    value: float  # parameter value
    index: int  # it lies between branch points index-1 and index
    fixed_point: np.ndarray
    gap_m: float
    period: int
    multipliers: np.ndarray
    critical: complex  # the multiplier on the unit circle (+1, -1 or a complex pair member)
    eigenvector: np.ndarray  # its eigenvector (real part; for PD the direction of the new branch)
    multiplier_error: float
    test_value: float  # the test function left at the located point (relative)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "param": self.param, "value": self.value,
                "index": self.index, "period": self.period, "gap_m": self.gap_m,
                "fixed_point": dict(zip(SECTION_COORDS, map(float, self.fixed_point))),
                "critical_multiplier": [float(self.critical.real), float(self.critical.imag)],
                "multipliers": [[float(m.real), float(m.imag)] for m in self.multipliers],
                "multiplier_error": self.multiplier_error}


@dataclass
class Branch:
    """A continued branch of period-n cycles: one row per point, in arclength order."""

    param: str
    period: int
    config: Config  # the walker at the start point
    gap_steps: float | None  # the gap follows the rest shape + this many steps (None: gap_m held)
    values: list[float] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)
    orbits: list[np.ndarray] = field(default_factory=list)
    multipliers: list[np.ndarray] = field(default_factory=list)
    cycle_times: list[float] = field(default_factory=list)
    gaps: list[float] = field(default_factory=list)
    min_normal_forces: list[float] = field(default_factory=list)
    bifurcations: list[Bifurcation] = field(default_factory=list)
    end_reason: str = ""
    n_map_evaluations: int = 0
    elapsed_s: float = 0.0
    segments: list[int] = field(default_factory=lambda: [0])  # first point of each segment
    _last: Any = field(default=None, repr=False)
    _evaluations: int = field(default=0, repr=False)

    def __len__(self) -> int:
        return len(self.values)

    @property
    def stable(self) -> np.ndarray:
        return np.array([np.max(np.abs(m)) < 1.0 for m in self.multipliers], dtype=bool)

    @property
    def speed_mps(self) -> np.ndarray:
        """Speed along the branch [m/s] (n step lengths per cycle)."""
        step = np.array([with_param(self.config, self.param, v).walker.step_length
                         for v in self.values])
        return self.period * step / np.array(self.cycle_times)

    @property
    def step_period_s(self) -> np.ndarray:
        return np.array(self.cycle_times) / self.period

    def coordinate(self, name: str) -> np.ndarray:
        """(n_points, period): a section coordinate at each of the cycle's n section states."""
        j = SECTION_COORDS.index(name)
        return np.array([o[:, j] for o in self.orbits])

    def cycle(self, i: int) -> LimitCycle:
        """The cycle at branch point i, recomputed with its Floquet error estimate."""
        config = with_param(self.config, self.param, self.values[i])
        return limit_cycle(config, self.period, guess=(self.points[i], self.gaps[i]))

    def to_dict(self) -> dict[str, Any]:
        return {
            "param": self.param,
            "period": self.period,
            "gap_steps": self.gap_steps,
            "n_points": len(self),
            "values": list(map(float, self.values)),
            "fixed_points": [dict(zip(SECTION_COORDS, map(float, z))) for z in self.points],
            "gap_m": list(map(float, self.gaps)),
            "stable": [bool(s) for s in self.stable],
            "speed_mps": list(map(float, self.speed_mps)),
            "step_period_s": list(map(float, self.step_period_s)),
            "spectral_radius": [float(np.max(np.abs(m))) for m in self.multipliers],
            "multipliers": [[[float(x.real), float(x.imag)] for x in m] for m in self.multipliers],
            "min_normal_force_N": list(map(float, self.min_normal_forces)),
            "bifurcations": [b.to_dict() for b in self.bifurcations],
            "segments": list(self.segments),
            "end_reason": self.end_reason,
            "n_map_evaluations": self.n_map_evaluations,
            "elapsed_s": self.elapsed_s,
        }


class _ParamMap:
    """H(u) = P^n(z; lambda) - z on u = (z, mu), lambda = scale * mu, with the gap policy."""

    def __init__(self, config: Config, param: str, period: int, gap_m: float,
                 gap_steps: float | None, scale: float, map_time_s: float):
        self.config = config
        self.param = param
        self.period = period
        self.gap_m = gap_m
        self.gap_steps = gap_steps
        self.scale = scale
        self.map_time_s = map_time_s
        self.n_evaluations = 0
        self._cache: dict[float, ReturnMap] = {}

    def value(self, mu: float) -> float:
        return self.scale * mu

    def rmap(self, mu: float) -> ReturnMap:
        rm = self._cache.get(mu)
        if rm is None:
            if len(self._cache) > 64:
                self._cache.clear()
            try:
                cfg = with_param(self.config, self.param, self.value(mu))
            except ParameterError as err:
                out = GaitError(f"{self.param} = {self.value(mu):.6g} is not allowed: {err}")
                out.invalid_parameter = True
                raise out from None
            gap = (self.gap_m if self.gap_steps is None
                   else rest_gap(cfg) + self.gap_steps * cfg.walker.step_length)
            rm = ReturnMap(cfg, gap, self.period, self.map_time_s)
            self._cache[mu] = rm
        return rm

    def residual(self, u: np.ndarray) -> np.ndarray:
        self.n_evaluations += 1
        return self.rmap(float(u[-1]))(u[:-1]) - u[:-1]

    def step(self, u: np.ndarray) -> MapStep:
        self.n_evaluations += 1
        return self.rmap(float(u[-1])).step(u[:-1])

    def jacobian(self, u: np.ndarray, h: float) -> np.ndarray:
        """(7, 8) = [DP - I, dP/dmu] by central differences; the parameter column one-sided
        (second order) where the parameter sits at the edge of its allowed range."""
        mu = float(u[-1])
        J = map_jacobian(lambda z: self.residual(np.append(z, mu)), u[:-1], h)
        hm = fd_steps(u[-1:], h)[0]
        side = {}
        for sign in (1.0, -1.0):
            try:
                side[sign] = self.residual(np.append(u[:-1], mu + sign * hm))
            except GaitError as err:
                if not getattr(err, "invalid_parameter", False):
                    raise
        if len(side) == 2:
            col = (side[1.0] - side[-1.0]) / (2 * hm)
        elif side:
            sign = next(iter(side))
            f2 = self.residual(np.append(u[:-1], mu + 2 * sign * hm))
            col = sign * (-3 * self.residual(u) + 4 * side[sign] - f2) / (2 * hm)
        else:
            raise GaitError(f"{self.param} cannot be varied here")
        return np.column_stack([J, col])


def _tangent(DH: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
    if previous is None:
        t = np.linalg.svd(DH)[2][-1]
    else:
        A = np.vstack([DH, previous])
        rhs = np.zeros(len(previous))
        rhs[-1] = 1.0
        t = np.linalg.solve(A, rhs)
    t /= np.linalg.norm(t)
    if previous is not None and t @ previous < 0:
        t = -t
    return t


def _correct(pm: _ParamMap, u_pred: np.ndarray, t: np.ndarray, DH: np.ndarray, h: float,
             fix_mu: float | None = None) -> tuple[np.ndarray, int]:
    """Newton on [H(u); t.(u - u_pred)] = 0 (or mu = fix_mu), the chord Jacobian refreshed when
    the residual stops falling fast. Returns (u, iterations); raises GaitError on failure."""
    u = u_pred.copy()
    row = t if fix_mu is None else np.eye(len(u))[-1]

    def extra(v):
        return float(row @ (v - u_pred)) if fix_mu is None else float(v[-1] - fix_mu)

    A = np.vstack([DH, row])
    res_prev = math.inf
    for it in range(1, CORRECTOR_MAX_ITER + 1):
        H = pm.residual(u)
        res = float(np.max(np.abs(H)))
        if res <= CORRECTOR_TOL and abs(extra(u)) <= CORRECTOR_TOL:
            return u, it - 1
        if res > 0.2 * res_prev:
            A = np.vstack([pm.jacobian(u, h), row])
        du = np.linalg.solve(A, -np.append(H, extra(u)))
        u = u + du
        res_prev = res
    H = pm.residual(u)
    if float(np.max(np.abs(H))) <= CORRECTOR_TOL:
        return u, CORRECTOR_MAX_ITER
    raise GaitError(f"the corrector did not converge (residual {float(np.max(np.abs(H))):.2e})")


@dataclass
class _Point:
    u: np.ndarray
    DH: np.ndarray
    t: np.ndarray
    mu: np.ndarray  # multipliers
    vec: np.ndarray
    tau: np.ndarray  # test functions
    step: MapStep


def _make_point(pm: _ParamMap, u: np.ndarray, t_prev: np.ndarray | None, h: float) -> _Point:
    DH = pm.jacobian(u, h)
    t = _tangent(DH, t_prev)
    J = DH[:, :-1] + np.eye(N_SECTION)
    mu, vec = sort_multipliers(*np.linalg.eig(J))
    return _Point(u, DH, t, mu, vec, test_functions(mu), pm.step(u))


def _record(branch: Branch, pm: _ParamMap, pt: _Point) -> None:
    branch.values.append(pm.value(float(pt.u[-1])))
    branch.points.append(pt.u[:-1].copy())
    branch.orbits.append(np.vstack([pt.u[None, :-1], pt.step.orbit[:-1]]))
    branch.multipliers.append(pt.mu.copy())
    branch.cycle_times.append(pt.step.time_s)
    branch.gaps.append(pm.rmap(float(pt.u[-1])).gap)
    branch.min_normal_forces.append(pt.step.min_normal_force_N)


def continuation(start: LimitCycle | Config | Mapping[str, Any] | None, param: str, to: float, *,
                 period: int = 1, bounds: tuple[float, float] | None = None, ds: float = 0.02,
                 ds_min: float = 1e-5, ds_max: float = 0.1, max_points: int = 200,
                 fd_step: float = FD_STEP, map_time_s: float = MAP_TIME_S,
                 max_borders: int = 4, _initial_tangent: np.ndarray | None = None) -> Branch:
    """Pseudo-arclength continuation of a cycle in ``param`` (one of :data:`CONTINUABLE`),
    from its current value towards ``to``, through folds.

    ``start``: a LimitCycle, or walker parameters to find the period-``period`` cycle from a
    simulated guess. The parameter enters the arclength scaled by its starting value (so ``ds``
    is a relative step; 0.02 is 2 % of the parameter, or 0.02 rad of the state, per step). The
    foot gap follows the rest shape plus the start cycle's number of steps when that is an
    integer (as in plain runs from Eq. 22), else it is held.

    Where the rear wheel's touchdown crosses the front one's (a *section border*: the section
    coordinates of the same cycle jump, the gap by one step length, and the multipliers may jump
    since the order of the two impacts changes), the cycle is found again on the other side by
    Newton from a few plain steps, recorded as a ``border`` point, and followed on (at most
    ``max_borders`` times).

    The branch ends at ``bounds`` (default: between the start value and ``to``), after
    ``max_points``, or where the cycle cannot be followed (the walker fails, the corrector fails
    at ``ds_min``): :attr:`Branch.end_reason` says which.

    Bifurcations are detected by sign changes of :func:`test_functions` between points and
    located by secant iterations along the arc: fold (+1; ``branch_point`` when the parameter
    does not turn), period doubling (-1), Neimark-Sacker (complex pair on the unit circle).
    """
    t_start = time.perf_counter()
    config = start.config if isinstance(start, LimitCycle) else as_config(start, {})
    param_value(config, param)
    if neutral_count(config):
        raise GaitError("continuation needs an isolated cycle; with k = c = 0 the halves are "
                        "decoupled and the cycle comes in a family (neutral multipliers)")
    if isinstance(start, LimitCycle):
        cycle = start
    else:
        cycle = limit_cycle(config, period, map_time_s=map_time_s)
    lam0 = param_value(config, param)
    scale = abs(lam0) if lam0 != 0 else 1.0
    lo, hi = bounds if bounds is not None else (min(lam0, to), max(lam0, to))
    if not lo <= lam0 <= hi:
        raise ParameterError(f"the start value {param} = {lam0:g} is outside the bounds "
                             f"[{lo:g}, {hi:g}]")
    steps = gap_in_steps(cycle.gap_m, config)
    gap_steps = float(round(steps)) if abs(steps - round(steps)) < 1e-6 else None
    pm = _ParamMap(config, param, cycle.period, cycle.gap_m, gap_steps, scale, map_time_s)
    branch = Branch(param, cycle.period, config, gap_steps)
    direction = 1.0 if to >= lam0 else -1.0
    pt = _make_point(pm, np.append(cycle.fixed_point, lam0 / scale), None, fd_step)
    if _initial_tangent is not None:
        pt.t = _initial_tangent / np.linalg.norm(_initial_tangent)
    elif pt.t[-1] * direction < 0:
        pt.t = -pt.t
    _record(branch, pm, pt)
    evaluations = 0
    while True:
        reason, border, ds = _follow(branch, pm, pt, (lo / scale, hi / scale), ds, ds_min, ds_max,
                                     max_points, fd_step)
        pt = branch._last
        if not border or len(branch.segments) > max_borders or len(branch) >= max_points:
            break
        try:
            pm, pt = _cross_border(branch, pm, pt, fd_step)
        except GaitError as err:
            value = pm.value(float(pt.u[-1]))
            reason = (f"the cycle reaches a section border at {param} = {value:.6g} (the rear "
                      f"wheel's touchdown meets the front one's) and no cycle continues it on "
                      f"the far side: a border collision (last try: {err})")
            branch.bifurcations.append(Bifurcation(
                "border_collision", param, value, len(branch) - 1, pt.u[:-1].copy(),
                pm.rmap(float(pt.u[-1])).gap, pm.period, pt.mu.copy(), complex(np.nan),
                np.zeros(N_SECTION), math.nan, 0.0))
            break
        evaluations += branch._evaluations
        ds = max(ds, 1e-3)
    branch.end_reason = reason
    branch.n_map_evaluations = pm.n_evaluations + evaluations
    branch.elapsed_s = time.perf_counter() - t_start
    return branch


def _follow(branch: Branch, pm: _ParamMap, pt: _Point, mu_range: tuple[float, float], ds: float,
            ds_min: float, ds_max: float, max_points: int, fd_step: float):
    """Follow one segment of the branch from pt. Returns (reason, ended at a border, ds)."""
    mu_lo, mu_hi = mu_range
    branch._last = pt
    while len(branch) < max_points:
        try:
            u_pred = pt.u + ds * pt.t
            u_new, iters = _correct(pm, u_pred, pt.t, pt.DH, fd_step)
            new = _make_point(pm, u_new, pt.t, fd_step)
            turn = math.degrees(math.acos(min(1.0, abs(float(new.t @ pt.t)))))
            if turn > MAX_TURN_DEG and ds > ds_min:
                raise GaitError(f"the tangent turned {turn:.0f} deg in one step")
        except GaitError as err:
            ds *= 0.5
            if ds < ds_min:
                return f"cannot follow the branch further: {err}", err.border, ds
            continue
        outside = not mu_lo - 1e-12 <= new.u[-1] <= mu_hi + 1e-12
        if outside:
            edge = mu_hi if new.u[-1] > mu_hi else mu_lo
            try:
                guess = pt.u + (new.u - pt.u) * (edge - pt.u[-1]) / (new.u[-1] - pt.u[-1])
                u_edge, _ = _correct(pm, guess, pt.t, pt.DH, fd_step, fix_mu=edge)
                new = _make_point(pm, u_edge, pt.t, fd_step)
            except GaitError:
                pass
        _detect(branch, pm, pt, new, fd_step)
        _record(branch, pm, new)
        pt = new
        branch._last = pt
        if outside:
            lo, hi = pm.value(mu_lo), pm.value(mu_hi)
            return f"reached the end of the range {branch.param} in [{lo:g}, {hi:g}]", False, ds
        if iters <= 2:
            ds = min(ds * 1.5, ds_max)
        elif iters >= 5:
            ds *= 0.7
    return f"reached max_points = {max_points}", False, ds


def _cross_border(branch: Branch, pm: _ParamMap, pt: _Point, fd_step: float):
    """Find the cycle on the far side of a section border and start a new segment there.

    One plain step from the last cycle's state, with the parameter moved a little either way,
    shows the rear wheel landing on the other side of the front's touchdown; Newton then finds
    the cycle in that description (the gap one step length different). It counts as the same
    branch only if its rear wheel sits next to the border on the far side; the new segment
    leaves the border. Where no such cycle exists the cycle ends at the border (a border
    collision of this piecewise-smooth map) and so does the branch.
    """
    from ..simulate import run_kernel

    lo, hi = pm.rmap(float(pt.u[-1]))._stance
    sign0 = 1.0 if pt.t[-1] >= 0 else -1.0
    mu_k = float(pt.u[-1])
    last: Exception | None = None
    guesses = []
    for sign in (sign0, -sign0):
        for rel in (1e-5, 1e-4, 1e-3, 3e-3, 1e-2):
            guesses.append(mu_k + sign * rel)
    for mu in guesses:
        try:
            rm = pm.rmap(mu)
            run = run_kernel(rm.config, section_state(pt.u[:-1], rm.gap, rm.config),
                             stop_after_front_steps=pm.period)
            if run.outcome != K.WALKING or run.cause != -4:
                continue
            sec = poincare_states(run.events, rm.config)[-1]
            z, gap = sec[:N_SECTION], float(sec[7])
            shift = round((gap - rm.gap) / rm.config.walker.step_length)
            if shift == 0:
                continue
            cycle = limit_cycle(rm.config, pm.period, guess=(z, gap), map_time_s=pm.map_time_s)
        except GaitError as err:
            last = err
            continue
        theta = cycle.fixed_point[0]
        if theta < lo:
            last = GaitError(f"the cycle found has its rear leg behind the stance range "
                             f"(theta_r = {theta:.6g} < {lo:.6g}): not a walking cycle")
            continue
        if min(abs(theta - lo), abs(theta - hi)) > BORDER_REACH:
            last = GaitError(f"the cycle found is not next to the border "
                             f"(theta_r = {theta:.4g})")
            continue
        gap_steps = None if pm.gap_steps is None else pm.gap_steps + shift
        new_pm = _ParamMap(pm.config, pm.param, pm.period, cycle.gap_m, gap_steps,
                           pm.scale, pm.map_time_s)
        branch._evaluations = pm.n_evaluations
        new = _make_point(new_pm, np.append(cycle.fixed_point, mu), None, fd_step)
        inward = 1.0 if abs(theta - lo) < abs(theta - hi) else -1.0
        if new.t[0] * inward < 0:
            new.t = -new.t
        branch.bifurcations.append(Bifurcation(
            "border", branch.param, pm.value(mu), len(branch), cycle.fixed_point.copy(),
            cycle.gap_m, pm.period, cycle.multipliers.copy(), complex(np.nan),
            np.zeros(N_SECTION), cycle.multiplier_error, 0.0))
        branch.segments.append(len(branch))
        _record(branch, new_pm, new)
        return new_pm, new
    raise GaitError(str(last) if last else "a step from the border lands the rear wheel on the "
                    "same side either way")


def _detect(branch: Branch, pm: _ParamMap, a: _Point, b: _Point, h: float) -> None:
    """Add the bifurcations between consecutive points a and b, located on the arc."""
    index = len(branch)
    for k, kind in enumerate(("fold", "period_doubling", "neimark_sacker")):
        if not a.tau[k] * b.tau[k] < 0:
            continue
        try:
            p = _locate(pm, a, b, k, h)
        except GaitError:
            p = b if abs(b.tau[k]) < abs(a.tau[k]) else a
        mu = p.mu
        if kind == "fold":
            i = int(np.argmin(np.abs(mu - 1.0)))
            if a.t[-1] * b.t[-1] > 0:
                kind = "branch_point"
        elif kind == "period_doubling":
            i = int(np.argmin(np.abs(mu + 1.0)))
        else:
            i_j = [(abs(abs(m) - 1.0), i) for i, m in enumerate(mu) if m.imag > 0]
            if not i_j:
                continue  # two real multipliers with product 1: a neutral saddle
            i = min(i_j)[1]
            if abs(abs(mu[i]) - 1.0) > 0.05:
                continue
        rm = pm.rmap(float(p.u[-1]))
        mu2 = np.linalg.eigvals(map_jacobian(rm, p.u[:-1], 2 * h))
        err = float(np.max(match_eigenvalues(mu, mu2)))
        scale = max(abs(a.tau[k]), abs(b.tau[k]))
        branch.bifurcations.append(Bifurcation(
            kind, branch.param, pm.value(float(p.u[-1])), index, p.u[:-1].copy(), rm.gap,
            branch.period, mu.copy(), complex(mu[i]), np.real(p.vec[:, i]).copy(), err,
            float(abs(p.tau[k]) / scale)))


def _locate(pm: _ParamMap, a: _Point, b: _Point, k: int, h: float) -> _Point:
    """Secant (Illinois) iterations on test function k along the arc from a to b; the arc is
    parametrised as the predictor step from a (b lies at t_a.(b - a) along a's tangent)."""
    s_b = float(a.t @ (b.u - a.u))
    lo_s, lo_f = 0.0, a.tau[k]
    hi_s, hi_f = s_b, b.tau[k]
    best = b
    side = 0
    for _ in range(LOCATE_MAX_ITER):
        s = (lo_s * hi_f - hi_s * lo_f) / (hi_f - lo_f)
        u, _ = _correct(pm, a.u + s * a.t, a.t, a.DH, h)
        p = _make_point(pm, u, a.t, h)
        f = p.tau[k]
        best = p
        if abs(hi_s - lo_s) < LOCATE_TOL * s_b:
            break
        if f * lo_f > 0:
            lo_s, lo_f = s, f
            if side == -1:
                hi_f *= 0.5
            side = -1
        else:
            hi_s, hi_f = s, f
            if side == 1:
                lo_f *= 0.5
            side = 1
    return best


def switch_at_period_doubling(branch: Branch, bif: Bifurcation, *,
                              bounds: tuple[float, float] | None = None, ds: float = 0.01,
                              max_points: int = 200, fd_step: float = FD_STEP,
                              map_time_s: float = MAP_TIME_S, **kwargs: Any) -> Branch:
    """Continue the period-2n branch born at the period doubling ``bif`` of ``branch``.

    At the PD point ``P^2n`` has a simple multiplier +1 and the doubled branch leaves it along
    the critical eigenvector v with the parameter stationary (a pitchfork of ``P^2n``): the
    first point solves ``P^2n(z) = z`` on the hyperplane ``v.(z - z_pd) = ds`` (the parameter
    free), is checked not to be the period-n cycle, and the branch is continued away from the
    PD point within ``bounds`` (default: the parent branch's parameter range).
    """
    if bif.kind != "period_doubling":
        raise ParameterError(f"branch switching needs a period doubling, not a {bif.kind}")
    param, n2 = branch.param, 2 * branch.period
    lam0 = param_value(branch.config, param)
    scale = abs(lam0) if lam0 != 0 else 1.0
    steps = gap_in_steps(bif.gap_m, branch.config)
    gap_steps = float(round(steps)) if branch.gap_steps is not None else None
    pm = _ParamMap(branch.config, param, n2, bif.gap_m, gap_steps, scale, map_time_s)
    v = bif.eigenvector / np.linalg.norm(bif.eigenvector)
    u_pd = np.append(bif.fixed_point, bif.value / scale)
    if bounds is None:
        bounds = (min(branch.values), max(branch.values))
    last: Exception | None = None
    for size in (ds, 2 * ds, 0.5 * ds, 4 * ds, 0.25 * ds):
        t = np.append(v, 0.0)
        u_pred = u_pd + size * t
        try:
            u, _ = _correct(pm, u_pred, t, pm.jacobian(u_pred, fd_step), fd_step)
            lam = pm.value(float(u[-1]))
            rm = pm.rmap(float(u[-1]))
            cycle = limit_cycle(rm.config, n2, guess=(u[:-1], rm.gap), fd_step=fd_step,
                                map_time_s=map_time_s)
        except GaitError as err:
            last = err
            continue
        if cycle.minimal_period < n2:
            last = GaitError("the corrector fell back onto the period-n branch")
            continue
        pt = _make_point(pm, np.append(cycle.fixed_point, lam / scale), None, fd_step)
        away = np.append(cycle.fixed_point - bif.fixed_point, 0.0)
        tangent = pt.t if pt.t @ away >= 0 else -pt.t
        lo, hi = bounds
        return continuation(cycle, param, hi if tangent[-1] >= 0 else lo,
                            bounds=(min(lo, lam), max(hi, lam)), ds=ds, max_points=max_points,
                            fd_step=fd_step, map_time_s=map_time_s, _initial_tangent=tangent,
                            **kwargs)
    raise GaitError(f"could not switch to the doubled branch at {param} = {bif.value:.6g}: "
                    f"{last}")


# ---- brute-force bifurcation diagram -----------------------------------------------------------


@dataclass
class BruteForce:
    """Plain runs from the rest shape at each parameter value (paper Fig. 8): the section states
    of the last ``n_last`` front steps, with outcome, gait period and speed."""

    param: str
    values: np.ndarray
    sections: list[np.ndarray]  # per value: (n_last, 8) section states (with the gap), or empty
    outcomes: list[str]
    gait_periods: list[int | None]
    speeds: list[float | None]

    def coordinate(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(parameter values, section values) flattened for a scatter plot."""
        j = SECTION_COORDS.index(name) if name in SECTION_COORDS else 7
        xs, ys = [], []
        for v, sec in zip(self.values, self.sections):
            if len(sec):
                xs.append(np.full(len(sec), v))
                ys.append(sec[:, j])
        if not xs:
            return np.empty(0), np.empty(0)
        return np.concatenate(xs), np.concatenate(ys)

    def to_dict(self) -> dict[str, Any]:
        return {"param": self.param, "values": list(map(float, self.values)),
                "outcomes": self.outcomes, "gait_periods": self.gait_periods,
                "speed_mps": self.speeds,
                "sections": [[dict(zip(SECTION_COORDS + ("gap_m",), map(float, row)))
                              for row in sec] for sec in self.sections]}


def brute_force(param: str, values: Sequence[float],
                config: Config | Mapping[str, Any] | None = None, *, n_last: int = 20,
                start: LimitCycle | None = None, follow: bool = False,
                **params: Any) -> BruteForce:
    """Plain runs at each value of ``param`` (config.run.t_end each), keeping the section states
    of the last ``n_last`` front steps of the walking runs.

    By default every run starts from the rest shape (Eq. 22), as the paper's Fig. 8 does. With
    ``follow=True`` each run starts where the previous one ended (its last front touchdown, the
    same section coordinates and gap on the new walker), so the diagram tracks one attractor and
    shows hysteresis; the first run starts from ``start`` (a LimitCycle) or the rest shape, and a
    run that does not walk hands the rest shape on.
    """
    from ..simulate import simulate

    base = as_config(config, params)
    out = BruteForce(param, np.asarray(values, dtype=float), [], [], [], [])
    first = (start.fixed_point, start.gap_m) if start is not None else None
    carry = first
    for v in out.values:
        try:
            cfg = with_param(base, param, float(v)).replace(output_rate=0.0)
            state = rest_state(cfg) if carry is None else section_state(*carry, cfg)
            traj = simulate(cfg, state=state)
        except ParameterError:
            out.sections.append(np.empty((0, 8)))
            out.outcomes.append("invalid")
            out.gait_periods.append(None)
            out.speeds.append(None)
            carry = None if follow else first
            continue
        walking = traj.outcome.value == "walking"
        sec = traj.poincare()[-n_last:] if walking else np.empty((0, 8))
        out.sections.append(sec)
        out.outcomes.append(traj.outcome.value)
        out.gait_periods.append(traj.gait_period)
        out.speeds.append(traj.measures["speed_mps"])
        if follow:
            carry = (sec[-1, :N_SECTION].copy(), float(sec[-1, 7])) if walking else None
    return out
