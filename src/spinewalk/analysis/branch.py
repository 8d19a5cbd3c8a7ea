"""The pieces of a continuation: parameters, branches, bifurcation records, the extended map
H(u) = P^n(z; lambda) - z with its Jacobian, and the pseudo-arclength corrector (docs/gait.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model.params import Config, ParameterError
from .cycles import LimitCycle, limit_cycle, sort_multipliers
from .return_map import (
    JACOBIANS,
    TIGHTER,
    MapStep,
    ReturnMap,
    fd_steps,
    jacobian_method,
    map_jacobian,
)
from .section import N_SECTION, SECTION_COORDS, GaitError, rest_gap

# ---- parameters of a continuation --------------------------------------------------------------

_DRIVES = ("top", "front", "bottom", "rear")
CONTINUABLE = ("m", "I", "R", "L", "m_l", "l_c", "I_l", "g", "phi", "alpha", "kappa", "a", "k",
               "c", "mass_ratio", *(f"A_{c}" for c in _DRIVES), *(f"psi_{c}" for c in _DRIVES),
               "T_rear", "T_front", "psi_T_rear", "psi_T_front",
               *(f"{b}_{h}" for b in ("m", "I", "m_l", "l_c", "I_l") for h in ("rear", "front")),
               *(f"{q}_{c}" for q in ("k", "c") for c in ("top", "front", "bottom", "rear")))
"""Parameters a cycle can be continued in. ``mass_ratio`` is the paper's "proportion of leg weight
to spine weight" (Fig. 8), m / m_l: it is varied through m_l with m fixed (the rod's inertia
follows m_l when I_l is left at its uniform-rod default). The controller's amplitudes and phases
(docs/model.md, Actuated spine) continue a cycle of the ``phase`` controller, which keeps the
walker autonomous; ``f`` belongs to the time-driven ``sine`` controller, which has no return
map, and ``t_ramp`` only shapes the start."""


def param_value(config: Config, name: str) -> float:
    """The current value of a continuation parameter (docs/model.md name or ``mass_ratio``)."""
    if name == "mass_ratio":
        return config.walker.m / config.walker.m_l
    if name not in CONTINUABLE:
        raise ParameterError(f"cannot continue in '{name}' (known: {', '.join(CONTINUABLE)})")
    return float(config.value(name))


def with_param(config: Config, name: str, value: float) -> Config:
    """A checked Config with one continuation parameter set."""
    if name == "mass_ratio":
        if not value > 0:
            raise ParameterError(f"mass_ratio = m / m_l must be > 0; got {value}")
        return config.replace(m_l=config.walker.m / value)
    if name not in CONTINUABLE:
        raise ParameterError(f"cannot continue in '{name}' (known: {', '.join(CONTINUABLE)})")
    return config.replace(**{name: float(value)})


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

    def coordinate(self, name: str) -> float:
        """A section coordinate (SECTION_COORDS) of the fixed point."""
        return float(self.fixed_point[SECTION_COORDS.index(name)])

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
                 gap_steps: float | None, scale: float, map_time_s: float,
                 jacobian: str = "variational"):
        if jacobian not in JACOBIANS:
            raise ParameterError(f"unknown Jacobian method '{jacobian}' (known: "
                                 f"{', '.join(JACOBIANS)})")
        self.method = jacobian_method(config, jacobian)  # fd for unlocated switches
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

    def state_jacobian(self, u: np.ndarray, h: float, tighter: float = 1.0) -> np.ndarray:
        """DP^n at u by the map's method (variational: tolerances divided by ``tighter``)."""
        mu = float(u[-1])
        if self.method == "variational":
            self.n_evaluations += 1
            return self.rmap(mu).linearize(u[:-1], tighter)[1]
        return map_jacobian(lambda z: self.residual(np.append(z, mu)) + z, u[:-1],
                            h if tighter == 1.0 else 2 * h)

    def check_jacobian(self, u: np.ndarray, h: float) -> np.ndarray:
        """The Jacobian the multiplier error is measured against (see cycles.floquet)."""
        return self.state_jacobian(u, h, TIGHTER if self.method == "variational" else 2.0)

    def jacobian(self, u: np.ndarray, h: float) -> np.ndarray:
        """(7, 8) = [DP - I, dP/dmu]: DP by the map's method, the parameter column by central
        differences with step h, one-sided (second order) where the parameter sits at the edge
        of its allowed range."""
        mu = float(u[-1])
        J = self.state_jacobian(u, h) - np.eye(N_SECTION)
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


