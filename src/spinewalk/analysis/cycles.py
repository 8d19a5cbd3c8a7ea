"""Limit cycles: Newton shooting on the return map and Floquet multipliers (docs/gait.md).

- :func:`limit_cycle`: Newton on ``P^n(z) - z = 0`` from a simulated guess, the Jacobian recomputed
  at every iterate (quadratic convergence; residuals kept in :attr:`LimitCycle.newton_residuals`),
  the minimum-norm least-squares step (SVD, cut-off ``RCOND``), which also works where the fixed
  point is not isolated (the decoupled rimless-wheel limit).
- Floquet multipliers: the eigenvalues of ``DP^n`` at the fixed point. By default ``DP^n`` comes
  from the variational equations and saltation matrices (``ReturnMap.linearize``); its error is the
  largest change of a multiplier when it is recomputed with tolerances ``TIGHTER`` times smaller.
  With ``jacobian="fd"``: central differences with step h, error the change between h and 2h.

Structurally neutral multipliers: with the gap out of the section, the walker's map has none,
and ``stable`` means all seven multipliers inside the unit circle. The exception is a decoupled
walker (``k = c = 0``): the rear wheel's phase along its own cycle is neutral (one multiplier 1);
with also ``l_c = 0`` each rod's angle and rate are constants of motion (four more multipliers 1,
in 2x2 Jordan blocks). These are marked in :attr:`LimitCycle.neutral` and left out of ``stable``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..model.geometry import State
from ..model.outcomes import Outcome
from ..model.params import Config, ParameterError, as_config
from ..simulate import simulate
from .return_map import (
    FD_STEP,
    JACOBIANS,
    MAP_TIME_S,
    TIGHTER,
    ReturnMap,
    check_autonomous,
    jacobian_method,
    map_jacobian,
)
from .section import (
    N_SECTION,
    SECTION_COORDS,
    GaitError,
    SectionState,
    gap_in_steps,
    section_state,
)

# Newton stops when the largest residual |P^n(z) - z| is below this [rad, rad/s]: well above the
# noise floor of a map evaluation at the default rtol = atol = 1e-10 (converged residuals reach
# 1e-12 to 1e-13), far below anything that matters for a gait.
NEWTON_TOL = 1e-9
NEWTON_MAX_ITER = 25
# Singular values of DP - I below RCOND times the largest are treated as zero in the Newton step:
# structurally neutral directions come out at the Jacobian's error (~1e-8), genuine ones
# (1 - multiplier) are far larger except next to a fold, where the min-norm step still converges.
RCOND = 1e-7

# A multiplier marked structurally neutral must lie this close to 1 (Jordan blocks of size 2
# split by ~sqrt(noise), ~1e-5).
NEUTRAL_TOL = 1e-3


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
    if all(law.k == 0 and law.c == 0 for law in s.laws + s.extra_laws):
        return 5 if all(b.l_c == 0 for b in w.bodies) else 1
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
    jacobian_error: float  # max abs(J - J_check), see floquet()
    multipliers: np.ndarray  # complex, by decreasing modulus
    eigenvectors: np.ndarray  # columns, same order
    multiplier_error: float  # max change of a multiplier between J and J_check
    neutral: np.ndarray  # bool: structurally neutral multipliers (left out of `stable`)
    newton_residuals: tuple[float, ...]  # max |P^n(z) - z| at each Newton iterate
    fd_step: float
    n_map_evaluations: int
    min_normal_force_N: float  # smallest stance normal force over the cycle (< 0: lift-off)
    elapsed_s: float = 0.0
    jacobian_method: str = "variational"  # one of JACOBIANS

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
        advance n step lengths in one cycle (docs/model.md's walking speed on the cycle)."""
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
    def section(self) -> SectionState:
        """The fixed point with its gap as a section state."""
        return SectionState(self.fixed_point, self.gap_m)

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
        what = (f"eigenvalues of the {N_SECTION}x{N_SECTION} Jacobian of P^{self.period} (the "
                f"return map at the front touchdown, gap held)")
        if self.jacobian_method == "fd":
            return (f"{what} by central finite differences, relative step {self.fd_step:g}; "
                    f"error = largest change of a multiplier with step {2 * self.fd_step:g}")
        return (f"{what} from the variational equations with saltation matrices at the "
                f"touchdowns and cable switches; error = largest change of a multiplier with "
                f"the integration tolerances {TIGHTER:g} times tighter")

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
            "jacobian_method": self.jacobian_method,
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
    traj = simulate(config.replace(output_rate=0.0), state=start)
    if traj.outcome is not Outcome.WALKING:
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
           h: float = FD_STEP, jac=None) -> tuple[np.ndarray, list[float], np.ndarray]:
    """Newton's method for ``f(z) = z`` with the Jacobian ``jac(z)`` (default: central differences
    of f with step h) at every iterate and a backtracking line search. Returns (z, residuals,
    Jacobian at the last iterate)."""
    z = np.asarray(z0, dtype=float).copy()
    r = f(z) - z
    residuals = [float(np.max(np.abs(r)))]
    eye = np.eye(len(z))
    J = None
    for _ in range(max_iter):
        if residuals[-1] <= tol:
            return z, residuals, J
        J = map_jacobian(f, z, h) if jac is None else jac(z)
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


def floquet(f, z: np.ndarray, h: float = FD_STEP, n_neutral: int = 0,
            method: str = "fd"):
    """Multipliers at a fixed point of f: (J, max abs(J - J_check), multipliers, eigenvectors,
    multiplier error, neutral mask). ``method`` "fd": J = J(h), J_check = J(2h) by central
    differences; "variational" (f a ReturnMap): J from the variational equations, J_check the same
    with the tolerances TIGHTER times smaller."""
    if method == "variational":
        J = f.linearize(z)[1]
        J2 = f.linearize(z, TIGHTER)[1]
    elif method == "fd":
        J = map_jacobian(f, z, h)
        J2 = map_jacobian(f, z, 2 * h)
    else:
        raise ParameterError(f"unknown Jacobian method '{method}' (known: {', '.join(JACOBIANS)})")
    mu, vec = np.linalg.eig(J)
    mu, vec = sort_multipliers(mu, vec)
    mu2 = np.linalg.eigvals(J2)
    err = float(np.max(match_eigenvalues(mu, mu2)))
    return J, float(np.max(np.abs(J - J2))), mu, vec, err, neutral_mask(mu, n_neutral)


def limit_cycle(config: Config | Mapping[str, Any] | None = None, period: int = 1, *,
                guess: State | LimitCycle | tuple[Sequence[float], float] | None = None,
                tol: float = NEWTON_TOL, max_iter: int = NEWTON_MAX_ITER, fd_step: float = FD_STEP,
                map_time_s: float = MAP_TIME_S, jacobian: str = "variational",
                **params: Any) -> LimitCycle:
    """The period-``period`` limit cycle near a guess, with its Floquet multipliers.

    ``config``: a Config, a dict of docs/model.md parameters, or None (defaults), with ``params``
    overriding by name. ``guess``: None (simulate ``config.run.t_end`` seconds from the rest shape
    and start from its last front touchdown), a start State to simulate from, a LimitCycle, or
    ``(z, gap)`` on the section. Newton shooting then solves ``P^n(z) = z``; it converges to
    unstable cycles as well, which plain simulation never shows. ``jacobian``: how Newton's and
    the multipliers' Jacobian is computed (``JACOBIANS``: "variational", the default, or "fd"
    with step ``fd_step``). A walker with a tension-only extra cable has no exact Jacobian (its
    switches carry no saltation): "variational" then means "fd" (the cycle's ``method`` says so).

    Raises :class:`GaitError` (a ParameterError) when the guess does not walk or Newton fails.
    """
    t0 = time.perf_counter()
    config = as_config(config, params)
    check_autonomous(config)  # before the guess run
    if isinstance(guess, LimitCycle):
        z0, gap = guess.fixed_point, guess.gap_m
    elif isinstance(guess, tuple):
        z0, gap = np.asarray(guess[0], dtype=float), float(guess[1])
    elif guess is None or isinstance(guess, State):
        z0, gap = simulated_guess(config, guess)
    else:
        raise ParameterError("guess must be None, a State, a LimitCycle or (z, gap)")
    if jacobian not in JACOBIANS:
        raise ParameterError(f"unknown Jacobian method '{jacobian}' (known: "
                             f"{', '.join(JACOBIANS)})")
    jacobian = jacobian_method(config, jacobian)
    rmap = ReturnMap(config, gap, period, map_time_s)
    jac = None if jacobian == "fd" else (lambda x: rmap.jacobian(x, jacobian))
    z, residuals, _ = newton(rmap, z0, tol=tol, max_iter=max_iter, h=fd_step, jac=jac)
    return _cycle_at(rmap, z, residuals, fd_step, t0, jacobian)


def _cycle_at(rmap: ReturnMap, z: np.ndarray, residuals, fd_step: float, t0: float,
              jacobian: str = "variational") -> LimitCycle:
    step = rmap.step(z)
    J, jerr, mu, vec, merr, neutral = floquet(rmap, z, fd_step, neutral_count(rmap.config),
                                              jacobian)
    # orbit[0] is the fixed point itself, then the states after each following front step.
    orbit = np.vstack([z[None, :], step.orbit[:-1]])
    return LimitCycle(rmap.base_config, rmap.period, rmap.gap, z.copy(), orbit, step.time_s, J,
                      jerr, mu, vec, merr, neutral, tuple(residuals), fd_step,
                      rmap.n_evaluations, step.min_normal_force_N, time.perf_counter() - t0,
                      jacobian)

