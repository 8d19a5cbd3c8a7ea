"""The walker with a step-to-step feedback law as a hybrid system: its return map on the section
extended by the controller's memory, the linearisation about a cycle, the discrete LQR gain, and
the closed loop's multipliers against the open loop's (docs/model.md, "Feedback controllers").

The open-loop return map (``analysis.return_map.ReturnMap``) with the memory's corrections going
from ``m`` to ``u`` over the step is ``z' = P(z, m, u)``. A law ``u = L(z, m, tau)`` closes it; the
closed loop's state on the section is ``X = (z, m)``, and ``(z, m, tau)`` for a law that reads the
last step's period ``tau`` (the speed law). Its Jacobian is the chain rule of

* ``A = dP/dz``, exact (the variational equations of ``ReturnMap.linearize``),
* ``B_from = dP/dm`` and ``B_to = dP/du``, and ``dtau'/d(z, m, u)``, by central differences
  (step :data:`INPUT_STEP`),
* ``dL/dz = -K``, ``dL/dm = D``, ``dL/dtau = k_v lambda / tau^2`` (``v = lambda / tau``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import _kernel as K
from ..analysis.cycles import LimitCycle, newton, sort_multipliers
from ..analysis.return_map import ReturnMap, fd_steps
from ..analysis.section import N_SECTION
from ..model.params import ParameterError
from .laws import FeedbackLaw
from .stepper import check_corrections

#: Central-difference step of the input and period columns (relative, as the map's FD_STEP): the
#: map is smooth in the corrections (they enter the strokes linearly, through the blend).
INPUT_STEP = 1e-6


def _memory(slots, m, u) -> np.ndarray:
    mem = np.zeros(2 * K.N_FB)
    mem[np.asarray(slots)] = m
    mem[K.N_FB + np.asarray(slots)] = u
    return mem


@dataclass(frozen=True)
class Linearisation:
    """The open-loop map about ``(z, m, u)``: ``z' ~ A dz + B_from dm + B_to du`` and the step's
    period ``tau' ~ tau + T_z dz + T_from dm + T_to du``."""

    z: np.ndarray
    m: np.ndarray
    u: np.ndarray
    z_next: np.ndarray
    tau: float
    A: np.ndarray  # (7, 7), exact
    B_from: np.ndarray  # (7, nu)
    B_to: np.ndarray  # (7, nu)
    T_z: np.ndarray  # (7,)
    T_from: np.ndarray  # (nu,)
    T_to: np.ndarray  # (nu,)


class FeedbackMap:
    """The one-step map of the walker whose corrections ``names`` go from ``m`` to ``u`` over the
    step, at foot gap ``gap``: ``(z, m, u) -> (z', tau')``."""

    def __init__(self, config, gap: float, names):
        self.config = config
        self.gap = float(gap)
        self.names = tuple(names)
        self.slots = check_corrections(config, self.names)

    def rmap(self, m, u) -> ReturnMap:
        return ReturnMap(self.config, self.gap, memory=_memory(self.slots, m, u))

    def __call__(self, z, m, u) -> tuple[np.ndarray, float]:
        step = self.rmap(m, u).step(z)
        return step.z_next, step.time_s

    def linearize(self, z, m, u, h: float = INPUT_STEP) -> Linearisation:
        z, m, u = (np.asarray(a, dtype=float) for a in (z, m, u))
        step, A = self.rmap(m, u).linearize(z)
        nu = len(self.slots)

        def column(f, x, j, hj):
            e = np.zeros_like(x)
            e[j] = hj
            (zp, tp), (zm, tm) = f(x + e), f(x - e)
            return (zp - zm) / (2 * hj), (tp - tm) / (2 * hj)

        cols = [column(lambda x: self(x, m, u), z, j, hj) for j, hj in enumerate(fd_steps(z, h))]
        T_z = np.array([c[1] for c in cols])
        out = {}
        for key, x0, f in (("from", m, lambda x: self(z, x, u)), ("to", u, lambda x: self(z, m, x))):
            cols = [column(f, x0, j, h) for j in range(nu)]
            out[key] = (np.column_stack([c[0] for c in cols]), np.array([c[1] for c in cols]))
        return Linearisation(z, m, u, step.z_next, step.time_s, A, out["from"][0], out["to"][0],
                             T_z, out["from"][1], out["to"][1])


@dataclass(frozen=True)
class ClosedLoop:
    """A cycle of the walker under a feedback law: the fixed point ``(z, m[, tau])`` of the closed
    loop's map, its Jacobian and multipliers, with the open loop's at the same strokes."""

    law: FeedbackLaw
    gap_m: float
    z: np.ndarray
    m: np.ndarray
    tau_s: float
    jacobian: np.ndarray
    multipliers: np.ndarray  # by decreasing modulus
    open_loop_multipliers: np.ndarray  # the open loop's (memory held at m), by decreasing modulus

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers[0]))

    @property
    def open_loop_spectral_radius(self) -> float:
        return float(np.abs(self.open_loop_multipliers[0]))

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0


def closed_loop_jacobian(lin: Linearisation, law: FeedbackLaw, step_length: float) -> np.ndarray:
    """The closed loop's Jacobian at a fixed point from the open loop's linearisation (chain
    rule, module doc): state (z, m), and (z, m, tau) when the law reads the speed."""
    L_z, L_m = -law.K, law.D
    rows_z = [lin.A + lin.B_to @ L_z, lin.B_from + lin.B_to @ L_m]
    rows_m = [L_z, L_m]
    if not law.uses_speed:
        return np.block([rows_z, rows_m])
    L_tau = law.k_v * step_length / lin.tau ** 2  # d/dtau of k_v (v_ref - lambda / tau)
    rows_z.append((lin.B_to @ L_tau)[:, None])
    rows_m.append(L_tau[:, None])
    rows_tau = [(lin.T_z + lin.T_to @ L_z)[None, :], (lin.T_from + lin.T_to @ L_m)[None, :],
                np.array([[lin.T_to @ L_tau]])]
    return np.block([rows_z, rows_m, rows_tau])


def closed_loop(config, law: FeedbackLaw, guess: LimitCycle | tuple[np.ndarray, float], *,
                m0: np.ndarray | None = None, tol: float = 1e-9) -> ClosedLoop:
    """The closed loop's cycle near ``guess`` (an open-loop LimitCycle or ``(z, gap)``), by
    Newton on the closed-loop map, and its multipliers against the open loop's."""
    if isinstance(guess, LimitCycle):
        z0, gap = guess.fixed_point, guess.gap_m
    else:
        z0, gap = np.asarray(guess[0], dtype=float), float(guess[1])
    fmap = FeedbackMap(config, gap, law.names)
    nu = len(law.names)
    lam = config.walker.step_length
    m_start = np.zeros(nu) if m0 is None else np.asarray(m0, dtype=float)
    tau0 = fmap(z0, m_start, m_start)[1]

    def unpack(X):
        return X[:N_SECTION], X[N_SECTION:N_SECTION + nu], (X[-1] if law.uses_speed else np.nan)

    def G(X):
        z, m, tau = unpack(X)
        u = law.update(z, m, lam / tau if law.uses_speed else np.nan)
        z1, tau1 = fmap(z, m, u)
        return np.concatenate([z1, u, [tau1] if law.uses_speed else []])

    X0 = np.concatenate([z0, m_start, [tau0] if law.uses_speed else []])
    X, _, _ = newton(G, X0, tol=tol)
    z, m, tau = unpack(X)
    u = law.update(z, m, lam / tau if law.uses_speed else np.nan)
    if np.any(np.abs(u) >= law.bound):
        raise ParameterError("the closed loop's cycle has a correction at its bound: the law "
                             "saturates there, and its linearisation is not the law's")
    lin = fmap.linearize(z, m, u)
    J = closed_loop_jacobian(lin, law, lam)
    mu = sort_multipliers(np.linalg.eigvals(J))[0]
    mu_open = sort_multipliers(np.linalg.eigvals(lin.A))[0]
    return ClosedLoop(law, gap, z, m, float(lin.tau), J, mu, mu_open)


def lqr_law(config, cycle: LimitCycle, names, *, q: float = 1.0, r: float = 1.0,
            bound=None) -> tuple[FeedbackLaw, Linearisation]:
    """The discrete LQR law about an open-loop cycle, on the corrections ``names``: the system
    ``(z, m)' = [[A, B_from], [0, 0]] (z, m) + [[B_to], [I]] u`` (A the cycle's exact Jacobian),
    cost ``sum q |dz|^2 + q |m|^2 + r |u|^2``; returns the law ``u = -K_z (z - z*) - K_m m`` and
    the linearisation it was designed on."""
    from scipy.linalg import solve_discrete_are

    nu = len(tuple(names))
    fmap = FeedbackMap(config, cycle.gap_m, names)
    zero = np.zeros(nu)
    lin = fmap.linearize(cycle.fixed_point, zero, zero)
    n = N_SECTION + nu
    Aa = np.zeros((n, n))
    Aa[:N_SECTION, :N_SECTION] = lin.A
    Aa[:N_SECTION, N_SECTION:] = lin.B_from
    Ba = np.vstack([lin.B_to, np.eye(nu)])
    Q = q * np.eye(n)
    R = r * np.eye(nu)
    P = solve_discrete_are(Aa, Ba, Q, R)
    Kg = np.linalg.solve(R + Ba.T @ P @ Ba, Ba.T @ P @ Aa)
    law = FeedbackLaw(tuple(names), Kg[:, :N_SECTION], -Kg[:, N_SECTION:], np.zeros(nu),
                      z_ref=cycle.fixed_point, bound=bound)
    return law, lin
