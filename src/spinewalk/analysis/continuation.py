"""Pseudo-arclength continuation of limit cycles in one parameter, bifurcation detection and
location, branch switching at a period doubling, and stepping across section borders
(docs/gait.md, "Continuation and bifurcations")."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import _kernel as K
from ..metrics import poincare_states
from ..model.params import Config, ParameterError, as_config
from ..simulate import run_kernel
from .branch import (
    BORDER_REACH,
    LOCATE_MAX_ITER,
    LOCATE_TOL,
    MAX_TURN_DEG,
    Bifurcation,
    Branch,
    _correct,
    _make_point,
    _ParamMap,
    _Point,
    _record,
    param_value,
)
from .cycles import LimitCycle, limit_cycle, match_eigenvalues, neutral_count
from .return_map import FD_STEP, MAP_TIME_S
from .section import N_SECTION, GaitError, gap_in_steps, section_state


def continuation(start: LimitCycle | Config | Mapping[str, Any] | None, param: str, to: float, *,
                 period: int = 1, bounds: tuple[float, float] | None = None, ds: float = 0.02,
                 ds_min: float = 1e-5, ds_max: float = 0.1, max_points: int = 200,
                 fd_step: float = FD_STEP, map_time_s: float = MAP_TIME_S,
                 max_borders: int = 4, jacobian: str = "variational",
                 _initial_tangent: np.ndarray | None = None) -> Branch:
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

    ``jacobian``: how DP^n is computed (``return_map.JACOBIANS``); the parameter column is always
    a central difference with relative step ``fd_step``.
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
        cycle = limit_cycle(config, period, map_time_s=map_time_s, jacobian=jacobian)
    lam0 = param_value(config, param)
    scale = abs(lam0) if lam0 != 0 else 1.0
    lo, hi = bounds if bounds is not None else (min(lam0, to), max(lam0, to))
    if not lo <= lam0 <= hi:
        raise ParameterError(f"the start value {param} = {lam0:g} is outside the bounds "
                             f"[{lo:g}, {hi:g}]")
    steps = gap_in_steps(cycle.gap_m, config)
    gap_steps = float(round(steps)) if abs(steps - round(steps)) < 1e-6 else None
    pm = _ParamMap(config, param, cycle.period, cycle.gap_m, gap_steps, scale, map_time_s,
                   jacobian)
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
            cycle = limit_cycle(rm.config, pm.period, guess=(z, gap), map_time_s=pm.map_time_s,
                                jacobian=pm.method)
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
                           pm.scale, pm.map_time_s, pm.method)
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
        mu2 = np.linalg.eigvals(pm.check_jacobian(p.u, h))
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
                              map_time_s: float = MAP_TIME_S, jacobian: str = "variational",
                              **kwargs: Any) -> Branch:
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
    pm = _ParamMap(branch.config, param, n2, bif.gap_m, gap_steps, scale, map_time_s,
                   jacobian)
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
                                map_time_s=map_time_s, jacobian=jacobian)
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
                            fd_step=fd_step, map_time_s=map_time_s, jacobian=jacobian,
                            _initial_tangent=tangent,
                            **kwargs)
    raise GaitError(f"could not switch to the doubled branch at {param} = {bif.value:.6g}: "
                    f"{last}")


