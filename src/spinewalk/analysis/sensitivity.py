"""The gait sensitivity norm (Hobbelen and Wisse 2007) of a limit cycle (docs/gait.md, "Gait
sensitivity"; docs/model.md, "Stochastic stability").

Definition. The disturbance is one front touchdown offset on the step terrain: the front wheel's
first forward touchdown after a section point of the cycle (step n = 0) meets the line
``z = -x tan(phi) + epsilon R``, every other touchdown of either wheel the plain slope. Two gait
indicators are measured over each front step n (from the front touchdown that ends step n - 1 to
the one that ends step n): the front wheel's step period ``tau_n`` and the hubs' midpoint step
length ``lambda_n`` (its displacement along the mean slope), each as its relative deviation from
the cycle's value, ``g_n = (dtau_n / tau*, dlambda_n / lambda*)``. The foot gap is neutral (its
multiplier is 1): after the bump the walker settles on a neighbouring cycle, and ``g_n`` tends to a
limit ``g_inf``. Then

    GSN = sqrt(sum_n sum_indicators ((g_n - g_inf) / epsilon)^2)      (dimensionless)

taken as epsilon -> 0; each indicator's part is the square root of its own sum, so that
``GSN^2 = gsn_period^2 + gsn_step_length^2``.

The linearised map. On the section right after a front touchdown, the state that a step on the
step terrain needs is x = (the 8 angles and rates, the foot gap along the slope, the front stance
line's offset above the rear's) (:data:`X_COORDS`; the rear's pending offset stays 0 under this
disturbance, so it is left out). One front step is ``x_{n+1} = A x_n + B u_n``,
``g_n = C x_n + D u_n``, with u_n the offset [m] of the line the front's next touchdown meets
(above the rear's). On the plain slope (x's offset 0, u = 0) the landing is at
``theta_f = phi - pi/N`` and the gap is conserved, so A's rows of theta_f, the gap and the offset
are known exactly (0, the gap's own 1, and 0); the seven free coordinates' block of A is the
return map's exact Jacobian (``LimitCycle.jacobian``, variational equations with saltation
matrices). The other columns of A (theta_f, the gap, the offset), B, C and D are central finite
differences of one simulated step (``_kernel.run.step_batch`` through the mesh method's
``mesh.front_steps``) with relative step :data:`FD_STEP`. With ``u_0 = epsilon R``:
``g_0 / epsilon = D R``, ``g_n / epsilon = C A^(n-1) B R`` (n >= 1), and
``g_inf / epsilon = C P B R`` with P the projector onto A's multiplier 1 (the gap's direction along
the family of cycles). The sum runs over ``d_n = (A - P)^(n-1) (I - P) B R`` until
``|d_n| <= SETTLED |d_1|`` (:data:`SETTLED`; the remaining terms shrink by the spectral radius per
step and change GSN^2 by less than 1e-20 of itself), at most :data:`MAX_TERMS` steps.

:func:`bump_response` simulates the same bump directly (the model vector's draws built here, only
the front's first one nonzero) and measures the indicators per front step; :func:`simulated_gsn`
forms the GSN from it, the check of the linearisation.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _kernel as K
from ..model.geometry import State, along_slope
from ..model.packing import pack, start_vector, with_ground
from ..model.params import Config, ParameterError
from ..simulate import kernel_options, max_steps
from .cycles import LimitCycle, limit_cycle
from .mesh import front_steps
from .return_map import MAP_TIME_S, ReturnMap, check_autonomous
from .section import Y_INDEX, GaitError

__all__ = ["FD_STEP", "INDICATORS", "MAX_TERMS", "N_X", "SETTLED", "TIGHTER_REFERENCE", "X_COORDS",
           "BumpResponse", "GaitSensitivity", "LinearStep", "bump_response", "gait_sensitivity",
           "impulse_response", "linear_step", "simulated_gsn", "step_length"]

INDICATORS = ("period", "step_length")
X_COORDS = ("theta_r", "gamma_r", "theta_f", "gamma_f", "dtheta_r", "dgamma_r", "dtheta_f",
            "dgamma_f", "gap_m", "front_offset_m")
N_X = len(X_COORDS)
GAP, OFFSET = K.N_MECH, K.N_MECH + 1  # the gap's and the front line offset's slots in x
# Relative finite-difference step of B, C, D and A's three columns: the return map's (FD_STEP,
# docs/gait.md): at rtol = atol = 1e-10 the map's integration error delta is ~1e-11, so the noise
# delta / h ~ 1e-6 at h = 1e-5, where the h^2 truncation (third derivatives ~1e4 through the
# touchdown times) is ~1e-6 too; the two balance there. The offsets' steps are h R [m].
FD_STEP = 1e-5
# How much tighter (rtol and atol) the reference step is that measures the integration error
# delta of the finite-difference points (DOP853's global error follows its tolerance).
TIGHTER_REFERENCE = 1000.0
SETTLED = 1e-13  # the sum stops once the deviation state is this small against its first value
MAX_TERMS = 100_000
# Offset (any positive value) that makes ``pack`` build a step-terrain model vector; its draws are
# replaced by zeros (mesh.transition_model), so it never enters a result.
_PACK_SIGMA = 1e-3


def _hub_midpoint(y: np.ndarray, feet: np.ndarray, R: float) -> np.ndarray:
    """The hubs' midpoint (x, z) [m] from the state's wheel angles and the stance feet."""
    hr = feet[0:2] + R * np.array([math.sin(y[K.TH_R]), math.cos(y[K.TH_R])])
    hf = feet[2:4] + R * np.array([math.sin(y[K.TH_F]), math.cos(y[K.TH_F])])
    return 0.5 * (hr + hf)


def step_length(y0, feet0, y1, feet1, config: Config) -> float:
    """The hubs' midpoint displacement along the mean slope from one section state to the next [m]."""
    w = config.walker
    d = _hub_midpoint(y1, feet1, w.R) - _hub_midpoint(y0, feet0, w.R)
    return float(along_slope(d[0], d[1], w.phi))


def _feet(x: np.ndarray, phi: float) -> np.ndarray:
    """Stance feet (x_r, z_r, x_f, z_f) of a section state x: the rear foot at the origin, the
    front one ``gap`` along the slope and on the line ``offset`` above the rear's (vertically)."""
    c, s = math.cos(phi), math.sin(phi)
    gap, off = x[GAP], x[OFFSET]
    return np.array([0.0, 0.0, gap * c + off * c * s, -gap * s + off * c * c])


def _x_of(y: np.ndarray, data: np.ndarray, phi: float) -> np.ndarray:
    """x (X_COORDS) of a state and run state right after a front touchdown."""
    f = data[K.D_FEET:K.D_FEET + 4]
    return np.concatenate([y[:K.N_MECH], [along_slope(f[2] - f[0], f[3] - f[1], phi),
                                          data[K.D_OFFSET[K.FRONT]] - data[K.D_OFFSET[K.REAR]]]])


def _section_x(cycle: LimitCycle) -> np.ndarray:
    y = np.asarray(cycle.state.reduced()[0])
    return np.concatenate([y[:K.N_MECH], [cycle.gap_m, 0.0]])


def _steps_config(config: Config) -> Config:
    """The map's walker (ReturnMap's: no ramp-in, no output) on the step terrain."""
    return ReturnMap(config, 0.0).config.replace(terrain="steps", terrain_sigma=_PACK_SIGMA)


class _StepMap:
    """One front step of a section state x with the front's next line at offset u [m] (all other
    offsets 0): the next x and the step's indicators (tau [s], lambda [m])."""

    def __init__(self, config: Config, tighter: float = 1.0):
        steps_config = _steps_config(config)
        if tighter != 1.0:
            r = steps_config.run
            steps_config = steps_config.replace(rtol=r.rtol / tighter, atol=r.atol / tighter)
        self.config = steps_config
        self._y_size = len(start_vector(steps_config, State(np.zeros(8), np.zeros(8))))

    def __call__(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(next x, indicators) of each row of xs with its offset us: (n, N_X), (n, 2)."""
        phi = self.config.walker.phi
        n = len(xs)
        ys = np.zeros((n, self._y_size))
        datas = np.zeros((n, K.D_SIZE))
        for i, x in enumerate(xs):
            ys[i, :K.N_MECH] = x[:K.N_MECH]
            datas[i, K.D_FEET:K.D_FEET + 4] = _feet(x, phi)
            datas[i, K.D_OFFSET[K.FRONT]] = x[OFFSET]
            datas[i, K.D_PREV[K.FRONT]] = x[OFFSET]
        outcome, cause, t_final, y_out, data_out, n_rear = front_steps(self.config, ys, datas,
                                                                        np.asarray(us))
        x_next = np.empty((n, N_X))
        ind = np.empty((n, 2))
        for i in range(n):
            if outcome[i] != K.WALKING or cause[i] != K.EndCause.FRONT_STEPS or n_rear[i] != 1:
                raise GaitError(f"the gait sensitivity is undefined here: a step from near the "
                                f"cycle did not end in one front and one rear touchdown "
                                f"(outcome {outcome[i]}, cause {cause[i]}, {n_rear[i]} rear "
                                f"touchdowns)")
            x_next[i] = _x_of(y_out[i], data_out[i], phi)
            ind[i] = (t_final[i], step_length(ys[i], datas[i, :4], y_out[i],
                                              data_out[i, K.D_FEET:K.D_FEET + 4], self.config))
        return x_next, ind


@dataclass(frozen=True)
class LinearStep:
    """One front step linearised at the cycle's section point: ``x' = A x + B u``,
    ``(dtau, dlambda) = C x + D u`` (x: X_COORDS, u: the front's next line offset [m])."""

    A: np.ndarray  # (10, 10)
    B: np.ndarray  # (10,) per metre of offset
    C: np.ndarray  # (2, 10) [s, m per unit of x]
    D: np.ndarray  # (2,) [s, m per metre of offset]
    tau_s: float  # the cycle's step period tau*
    lambda_m: float  # the cycle's midpoint step length lambda* (the step length 2 R sin(pi/N))
    fd_error: float  # bound on the finite-difference entries' error (docs: fd_jacobian_bound)


@dataclass(frozen=True)
class GaitSensitivity:
    """The gait sensitivity norm of a cycle and its parts (module docstring)."""

    gsn: float
    gsn_period: float
    gsn_step_length: float
    response: np.ndarray  # (n_terms, 2): g_n / epsilon, n = 0 .. n_terms - 1 (INDICATORS)
    g_inf: np.ndarray  # (2,): its limit, per epsilon
    n_terms: int
    gsn_fd_change: float  # |GSN| change with the finite-difference step doubled
    linear: LinearStep
    elapsed_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"gsn": self.gsn, "gsn_period": self.gsn_period,
                "gsn_step_length": self.gsn_step_length,
                "gsn_g_inf": {k: float(v) for k, v in zip(INDICATORS, self.g_inf)},
                "gsn_terms": self.n_terms, "gsn_fd_change": self.gsn_fd_change,
                "gsn_time_s": self.elapsed_s}


def _projector(A: np.ndarray) -> np.ndarray:
    """P = v w^T: the projector onto A's multiplier 1, the gap's direction (v: A v = v with
    v_gap = 1; w: w^T A = w^T with w_gap = 1; the gap's row and column make w^T v = 1)."""
    eye = np.eye(N_X)
    keep = [j for j in range(N_X) if j != GAP]
    v = np.zeros(N_X)
    v[GAP] = 1.0
    v[keep] = np.linalg.solve((A - eye)[np.ix_(keep, keep)], -A[keep, GAP])
    w = np.zeros(N_X)
    w[GAP] = 1.0
    w[keep] = np.linalg.solve((A - eye)[np.ix_(keep, keep)].T, -A[GAP, keep])
    return np.outer(v, w) / (w @ v)


def impulse_response(lin: LinearStep, R: float) -> tuple[np.ndarray, np.ndarray]:
    """(g_n / epsilon for n = 0, 1, ... until settled (module docstring), g_inf / epsilon) of the
    bump u_0 = epsilon R. Raises GaitError when the deviation does not settle (an unstable or
    neutral cycle: the GSN is infinite)."""
    scale = np.array([lin.tau_s, lin.lambda_m])
    P = _projector(lin.A)
    As = lin.A - P
    b = lin.B * R
    g_inf = lin.C @ (P @ b) / scale
    out = [lin.D * R / scale]
    d = b - P @ b
    first = float(np.linalg.norm(d))
    for _ in range(MAX_TERMS):
        out.append(lin.C @ d / scale)
        if np.linalg.norm(d) <= SETTLED * first:
            return np.array(out), g_inf
        d = As @ d
    raise GaitError(f"the response to a bump did not settle in {MAX_TERMS} steps: the cycle is "
                    f"not stable, and its gait sensitivity norm is infinite")


def _norms(response: np.ndarray, g_inf: np.ndarray) -> tuple[float, float, float]:
    parts = np.sqrt(np.sum((response - g_inf) ** 2, axis=0))
    return float(math.hypot(*parts)), float(parts[0]), float(parts[1])


def linear_step(cycle: LimitCycle, h: float = FD_STEP) -> tuple[LinearStep, LinearStep]:
    """The cycle's step linearised with finite-difference step h, and with 2h (its check)."""
    config = cycle.config
    check_autonomous(config)
    if cycle.minimal_period != 1:
        raise GaitError("the gait sensitivity norm is computed for period-1 gaits; this cycle "
                        f"has period {cycle.minimal_period}")
    if cycle.period == 1:
        J7 = cycle.jacobian
    else:  # a period-1 cycle found as a fixed point of P^n: the one-step map's Jacobian
        J7 = ReturnMap(config, cycle.gap_m).jacobian(cycle.fixed_point, cycle.jacobian_method)
    R = config.walker.R
    x0 = _section_x(cycle)
    # Columns by finite differences: theta_f, the gap, the offset (of x), then u.
    fd_cols = [K.TH_F, GAP, OFFSET, N_X]
    xs, us = [x0], [0.0]
    for s in (h, 2 * h):
        for j in range(N_X + 1):  # C needs every column of x
            hj = s * R if j in (OFFSET, N_X) else s * max(1.0, abs(x0[j]))
            for sign in (1.0, -1.0):
                x = x0.copy()
                u = 0.0
                if j == N_X:
                    u = sign * hj
                else:
                    x[j] += sign * hj
                xs.append(x)
                us.append(u)
    xs, us = np.array(xs), np.array(us)
    step = _StepMap(config)
    x_next, ind = step(xs, us)
    x_tight, ind_tight = _StepMap(config, TIGHTER_REFERENCE)(xs, us)
    delta = float(max(np.max(np.abs(x_next - x_tight)), np.max(np.abs(ind - ind_tight))))
    out = np.column_stack([x_next, ind])  # (rows, 12): x', tau, lambda
    jac = {}
    k = 1
    for s in (h, 2 * h):
        cols = []
        for j in range(N_X + 1):
            hj = s * R if j in (OFFSET, N_X) else s * max(1.0, abs(x0[j]))
            cols.append((out[k] - out[k + 1]) / (2 * hj))
            k += 2
        jac[s] = np.column_stack(cols)  # (12, 11)
    lins = []
    change = np.abs(jac[h] - jac[2 * h])
    err = (max(float(np.max(change[:N_X, fd_cols])), float(np.max(change[N_X:])))
           + 1.5 * delta / (h * min(R, 1.0)))
    for s in (h, 2 * h):
        J = jac[s]
        A = np.zeros((N_X, N_X))
        A[np.ix_(Y_INDEX, Y_INDEX)] = J7
        for j in (K.TH_F, GAP):  # on the plain slope: landing at phi - pi/N, the gap kept
            A[list(Y_INDEX), j] = J[list(Y_INDEX), j]
        A[GAP, GAP] = 1.0
        A[:, OFFSET] = J[:N_X, OFFSET]
        A[OFFSET, OFFSET] = 0.0  # the front steps down onto the rear's line
        B = J[:N_X, N_X].copy()
        B[OFFSET] = 1.0  # the front now stands on the line it landed on
        C = J[N_X:, :N_X].copy()
        D = J[N_X:, N_X].copy()
        lins.append(LinearStep(A, B, C, D, cycle.step_period_s, config.walker.step_length, err))
    return lins[0], lins[1]


def gait_sensitivity(config: Config | dict | None = None, cycle: LimitCycle | None = None, *,
                     fd_step: float = FD_STEP, **params: Any) -> GaitSensitivity:
    """The gait sensitivity norm of ``cycle`` (default: the period-1 limit cycle of ``config``
    with ``params``), as the module docstring defines it: the linearised map's response to one
    front touchdown offset epsilon R, summed until it settles.

    ``GSN = sqrt(sum_n sum_indicators ((g_n - g_inf) / epsilon)^2)`` over the two indicators
    ``dtau_n / tau*`` (the front's step period) and ``dlambda_n / lambda*`` (the hubs' midpoint
    step length along the mean slope), with n = 0 the step that ends on the bump. Raises
    GaitError for a cycle whose response does not settle (not stable), or of period > 1."""
    t0 = time.perf_counter()
    if cycle is None:
        cycle = limit_cycle(config, **params)
    elif config is not None or params:
        raise ParameterError("give either a cycle or a config, not both")
    if not cycle.stable:
        raise GaitError(f"the cycle is not stable (spectral radius {cycle.spectral_radius:.6g}): "
                        f"a bump's response grows, and its gait sensitivity norm is infinite")
    lin, lin2 = linear_step(cycle, fd_step)
    R = cycle.config.walker.R
    response, g_inf = impulse_response(lin, R)
    gsn, period, length = _norms(response, g_inf)
    gsn2 = _norms(*impulse_response(lin2, R))[0]
    return GaitSensitivity(gsn, period, length, response, g_inf, len(response),
                           abs(gsn2 - gsn), lin, time.perf_counter() - t0)


# ---- the direct simulation -------------------------------------------------------------------


@dataclass(frozen=True)
class BumpResponse:
    """The indicators of each front step of a simulated run from the cycle's section point with
    one front touchdown offset ``epsilon R`` (step 0 ends on it)."""

    epsilon: float
    period_s: np.ndarray  # tau_n [s], n = 0 .. n_steps - 1
    step_length_m: np.ndarray  # lambda_n [m]


def bump_response(cycle: LimitCycle, epsilon: float, n_steps: int,
                  tighter: float = 1.0) -> BumpResponse:
    """Simulate ``n_steps`` front steps from the cycle's section point on the step terrain whose
    only nonzero offset is the front wheel's first forward touchdown, ``epsilon R`` (the model
    vector's draws built here), and measure each step's period and midpoint step length.
    ``tighter`` divides the integration tolerances (an error estimate)."""
    if not math.isfinite(epsilon):
        raise ParameterError(f"epsilon must be finite; got {epsilon}")
    if n_steps < 1:
        raise ParameterError(f"n_steps must be >= 1; got {n_steps}")
    config = _steps_config(cycle.config)
    r = config.run
    start = cycle.state
    base = pack(config, start)
    n = n_steps + 8  # draws per wheel, more than the run can take
    draws = np.zeros(2 * n)  # the rear's, then the front's
    draws[n] = epsilon * config.walker.R
    p = K.Packed(K.frozen(with_ground(base.model, draws, n)), base.data.copy())
    for half in (K.REAR, K.FRONT):  # as pack: each wheel's first offset drawn at the start
        p.data[K.D_NEXT[half]] = draws[half * n]
        p.data[K.D_DRAWS[half]] = 1.0
    y0 = start_vector(config, start)
    t_end = n_steps * MAP_TIME_S
    options = kernel_options(r, max_steps(t_end), tighter)
    res = K.simulate_kernel(p, y0, 0.0, t_end, options, np.empty(0), r.stop_on_lift_off,
                            4 * n_steps + 64, n_steps)
    ev = res.events[:res.n_events]
    if res.outcome != K.WALKING or res.cause != K.EndCause.FRONT_STEPS:
        raise GaitError(f"the run over the bump epsilon = {epsilon:g} did not walk "
                        f"{n_steps} front steps (outcome {res.outcome}, cause {res.cause})")
    if np.any(ev[:, K.EV_DIR] != K.FORWARD):
        raise GaitError("the run over the bump rolled backwards")
    front = ev[ev[:, K.EV_WHEEL] == K.FRONT]
    rear_t = ev[ev[:, K.EV_WHEEL] == K.REAR, K.EV_T]
    times = np.concatenate([[0.0], front[:, K.EV_T]])
    if np.any(np.histogram(rear_t, bins=times)[0] != 1):
        raise GaitError("the run over the bump took a step with other than one rear touchdown")
    ys = np.vstack([y0[None, :K.NY], front[:, K.EV_Y_AFTER_COLS]])
    feet = np.vstack([start.reduced()[1][None, :], front[:, K.EV_FEET_AFTER_COLS]])
    lengths = np.array([step_length(ys[k], feet[k], ys[k + 1], feet[k + 1], config)
                        for k in range(n_steps)])
    return BumpResponse(float(epsilon), np.diff(times), lengths)


def simulated_gsn(cycle: LimitCycle, epsilon: float, n_steps: int, tighter: float = 1.0
                  ) -> tuple[float, float, float, np.ndarray]:
    """(GSN, its period part, its step-length part, g_n / epsilon) from simulation: the bump run
    against the same run without the bump (so the cycle's own Newton residual cancels), each
    indicator over the cycle's value, g_inf the last step's (``n_steps`` must let it settle)."""
    bump = bump_response(cycle, epsilon, n_steps, tighter)
    flat = bump_response(cycle, 0.0, n_steps, tighter)
    scale = np.array([cycle.step_period_s, cycle.config.walker.step_length])
    g = np.column_stack([bump.period_s - flat.period_s,
                         bump.step_length_m - flat.step_length_m]) / scale / epsilon
    gsn, period, length = _norms(g, g[-1])
    return gsn, period, length, g
