"""The paper's claims against this model's numbers: each a :class:`~.paper.Claim` with a verdict.

:func:`evaluate_claims` sets every claim of the paper (the peaks, valley and failure regions of
Fig. 4, the gaits, phase and tensions of Fig. 6 / 7, the mass-ratio trends of Fig. 8) against the
sweeps and the 40 s traces of :func:`spinewalk.studies.reproduce.reproduce`; :data:`VERDICT_RULES`
says, for report.md, how each verdict is computed. Outcomes are compared by their stored codes
(``spinewalk.studies.schema``), never by their texts.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from ..model.outcomes import Outcome
from ..simulate import Trajectory
from .paper import PAPER_BEST, PAPER_PEAKS, PAPER_VALLEY, TRACE_SECONDS, Claim, pct
from .schema import WALKING, labels

#: What counts as each failure of Fig. 4(b) (docs/model.md, Outcomes): tipping is a rod's top on
#: the ground or, in a reading with ``stop_on_lift_off``, a stance foot lifting off; cessation is
#: ``stalled`` (a backward touchdown, no step for ``stall_time``, a step slower than
#: ``stall_speed``).
TIP = (Outcome.FELL, Outcome.LIFTED_OFF)
CESSATION = (Outcome.STALLED,)
COLLAPSE = (Outcome.COLLAPSED,)


def _speed_grid(ds: xr.Dataset) -> np.ndarray:
    return ds["speed_mps"].where(ds["outcome"] == WALKING).transpose("alpha", "kappa").values


def _index(ds: xr.Dataset, alpha: float, kappa: float) -> tuple[int, int]:
    i = int(np.argmin(np.abs(ds["alpha"].values - alpha)))
    j = int(np.argmin(np.abs(ds["kappa"].values - kappa)))
    return i, j


def _neighbours(grid: np.ndarray, i: int, j: int) -> np.ndarray:
    """The (up to) 8 cells around (i, j)."""
    rows = np.arange(grid.shape[0])[:, None]
    cols = np.arange(grid.shape[1])[None, :]
    ring = (np.abs(rows - i) <= 1) & (np.abs(cols - j) <= 1) & ~((rows == i) & (cols == j))
    return grid[ring]


def _rank(grid: np.ndarray, value: float, fastest: bool) -> tuple[int, int]:
    finite = grid[np.isfinite(grid)]
    better = np.sum(finite > value) if fastest else np.sum(finite < value)
    return int(better) + 1, int(finite.size)


def _cell_text(ds: xr.Dataset, i: int, j: int) -> str:
    a, k = float(ds["alpha"].values[i]), float(ds["kappa"].values[j])
    return f"alpha = {a:g} deg, kappa = {pct(k)}"


def claim_extremum(ds: xr.Dataset, point: tuple[float, float], fastest: bool) -> Claim:
    """A peak (fastest=True) or the valley of the paper, at our grid cell nearest to it."""
    grid = _speed_grid(ds)
    i, j = _index(ds, *point)
    v = grid[i, j]
    what = "peak" if fastest else "valley"
    paper = (f"a {what} of walking speed near alpha = {point[0]:g} deg, kappa = "
             f"{pct(point[1])}")
    if not np.isfinite(v):
        out = labels(ds["outcome"]).transpose("alpha", "kappa").values[i, j]
        return Claim(f"Fig. 4 {what}", paper, f"{_cell_text(ds, i, j)} does not walk ({out})",
                     "differs")
    near = _neighbours(grid, i, j)
    near = near[np.isfinite(near)]
    rank, n = _rank(grid, v, fastest)
    local = bool(near.size) and (v >= near.max() if fastest else v <= near.min())
    word = "fastest" if fastest else "slowest"
    shape = ("a local maximum" if fastest else "a local minimum") if local \
        else "not a local extremum"
    if near.size:
        extreme = near.max() if fastest else near.min()
        around = (f"its 8 neighbours span {near.min():.4f}..{near.max():.4f} m/s"
                  f"{'' if local else f', {extreme:.4f} beyond it'}")
    else:  # a walking cell alone among failures: no speed around it to compare with
        around = "none of its neighbours walks"
    ours = (f"{v:.4f} m/s at {_cell_text(ds, i, j)}: {rank}{_ordinal(rank)} {word} of {n} "
            f"walking cells; {shape} ({around})")
    top = rank <= max(1, math.ceil(0.25 * n))
    verdict = "agrees" if local and top else ("partly" if local or top else "differs")
    return Claim(f"Fig. 4 {what}", paper, ours, verdict)


def _ordinal(n: int) -> str:
    return "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")


def claim_global(ds: xr.Dataset, best: dict, valley: dict) -> Claim:
    paper = ("best point alpha = 150 deg, kappa = 80 % (Fig. 6); a pronounced valley around "
             "120 deg / 60 %; the rest of the surface relatively smooth")
    grid = _speed_grid(ds)
    finite = grid[np.isfinite(grid)]
    ours = (f"fastest {best['speed_mps']:.4f} m/s at alpha = {best['alpha']:g} deg, kappa = "
            f"{pct(best['kappa'])}; slowest walking {valley['speed_mps']:.4f} m/s at "
            f"alpha = {valley['alpha']:g} deg, kappa = {pct(valley['kappa'])}; walking cells "
            f"span {finite.min():.3f}..{finite.max():.3f} m/s, median {np.median(finite):.3f}")
    same_best = _index(ds, *PAPER_BEST) == _index(ds, best["alpha"], best["kappa"])
    same_valley = _index(ds, *PAPER_VALLEY) == _index(ds, valley["alpha"], valley["kappa"])
    verdict = "agrees" if same_best and same_valley else ("partly" if same_best or same_valley
                                                          else "differs")
    return Claim("Fig. 4 best and worst cells", paper, ours, verdict)


def regions(ds: xr.Dataset) -> dict[str, tuple[slice, slice]]:
    """The grid in thirds: alpha bottom/middle/upper x kappa left/middle/right (the paper's
    top view has kappa horizontal and alpha vertical)."""
    def thirds(n: int) -> list[slice]:
        edges = np.linspace(0, n, 4).round().astype(int)
        return [slice(edges[k], edges[k + 1]) for k in range(3)]

    rows, cols = thirds(ds.sizes["alpha"]), thirds(ds.sizes["kappa"])
    names = {}
    for r, rn in zip(rows, ("bottom", "middle", "upper")):
        for c, cn in zip(cols, ("left", "middle", "right")):
            names[f"{rn}-{cn}"] = (r, c)
    return names


def _region_text(ds: xr.Dataset, sl: tuple[slice, slice]) -> tuple[str, dict[int, int]]:
    """A third's box and outcomes in words, and its tally: outcome code -> cells."""
    codes = ds["outcome"].transpose("alpha", "kappa").values[sl]
    text = labels(ds["outcome"]).transpose("alpha", "kappa").values[sl]
    a, k = ds["alpha"].values[sl[0]], ds["kappa"].values[sl[1]]
    found, counts = np.unique(codes, return_counts=True)
    tally = dict(zip(found.tolist(), counts.tolist()))
    name = {int(c): str(text[codes == c][0]) for c in found}
    by_name = sorted(tally.items(), key=lambda t: name[t[0]])  # ties: in the labels' order
    box = (f"alpha {a.min():g}..{a.max():g} deg x kappa {pct(k.min())}..{pct(k.max())}")
    return box + ": " + ", ".join(f"{v} {name[c]}" for c, v in sorted(by_name,
                                                                       key=lambda t: -t[1])), tally


def claim_failures(ds: xr.Dataset) -> list[Claim]:
    """The paper's three failure regions and causes, against the outcomes in those thirds."""
    reg = regions(ds)
    cases = [("upper-middle", COLLAPSE, "the spine collapses: the cables' tension is "
              "too small to hold it"),
             ("bottom-right", CESSATION, "walking stops: the spine dissipates too much "
              "energy"),
             ("bottom-left", TIP, "it tips forward or backward: the spine's centre of "
              "mass is too high")]
    claims = []
    collapsed = Outcome.COLLAPSED.code
    for name, expected, cause in cases:
        text, tally = _region_text(ds, reg[name])
        n = sum(tally.values())
        hit = sum(tally.get(o.code, 0) for o in expected)
        where = [r for r, sl in reg.items()
                 if any(_region_text(ds, sl)[1].get(o.code, 0) for o in expected)]
        what = " or ".join(f"'{o}'" for o in expected)
        ours = f"{name} third ({text})"
        ours += (f"; {what} occurs in the {', '.join(where)} third(s)" if where
                 else f"; {what} occurs nowhere on the grid")
        if expected == COLLAPSE and np.any(ds["outcome"].values == collapsed):
            cause_text = _causes_of(ds, collapsed)
            ours += f"; collapse causes on the grid: {cause_text}"
        verdict = "agrees" if hit > n / 2 else ("partly" if hit or where else "differs")
        claims.append(Claim(f"failures, {name} of Fig. 4(b)", f"{name}: {cause}", ours, verdict))
    return claims


def _causes_of(ds: xr.Dataset, outcome: int) -> str:
    """The causes of the cells with outcome code ``outcome``, most frequent first."""
    out = ds["outcome"].values.ravel()
    cause = labels(ds["cause"]).values.ravel()[out == outcome]
    names, counts = np.unique(cause, return_counts=True)
    return ", ".join(f"{c} ({n})" for n, c in sorted(zip(counts, names), reverse=True))


def _gait_text(ds: xr.Dataset, i: int, j: int) -> tuple[str, int | None]:
    if ds["outcome"].transpose("alpha", "kappa").values[i, j] != WALKING:
        out = labels(ds["outcome"]).transpose("alpha", "kappa").values[i, j]
        return f"{out} at {_cell_text(ds, i, j)}", None
    n = int(ds["gait_period"].transpose("alpha", "kappa").values[i, j])
    return (f"period-{n}" if n else "no period up to max_period (multi-period)") + \
        f" at {_cell_text(ds, i, j)}", n


def claim_gait_periods(ds: xr.Dataset, best: dict, valley: dict) -> list[Claim]:
    best_text, best_n = _gait_text(ds, *_index(ds, *PAPER_BEST))
    ours_best_text, ours_best_n = _gait_text(ds, *_index(ds, best["alpha"], best["kappa"]))
    valley_text, valley_n = _gait_text(ds, *_index(ds, *PAPER_VALLEY))
    ours_valley_text, ours_valley_n = _gait_text(ds, *_index(ds, valley["alpha"],
                                                             valley["kappa"]))
    walking = ds["outcome"].values == WALKING
    periods = ds["gait_period"].values[walking]
    tally = ", ".join(f"{np.sum(periods == n)} period-{n}" for n in sorted(set(periods)) if n) + \
        (f", {np.sum(periods == 0)} without a period" if np.any(periods == 0) else "")
    single = [best_n, ours_best_n].count(1)
    double = [valley_n, ours_valley_n].count(2)
    return [
        Claim("gait at the best point (Fig. 6b)", "single-period gait",
              f"paper's point: {best_text}; our fastest: {ours_best_text} (all walking cells: "
              f"{tally})", "agrees" if single == 2 else ("partly" if single else "differs")),
        Claim("gait in the valley (Fig. 7b)", "double-period gamma_f",
              f"paper's valley: {valley_text}; our slowest: {ours_valley_text}",
              "agrees" if double == 2 else ("partly" if double else "differs")),
    ]


def _front_impacts(traj: Trajectory, seconds: float) -> np.ndarray:
    ev = traj.events
    t = ev["time"].values
    mask = (ev["wheel"].values == "front") & (ev["direction"].values == 1) & \
        (t >= traj.t_final - seconds)
    return t[mask]


def trough_lag(traj: Trajectory) -> tuple[float, float, int] | None:
    """Where gamma_f's trough falls relative to theta_f's peak (the front impact), in step
    periods, over the last 3 s: (mean, spread, steps), or None when the run does not walk."""
    period = traj.measures["step_period_s"]
    if period is None:
        return None
    ts = traj.timeseries.sel(time=slice(traj.t_final - TRACE_SECONDS, None))
    t = ts["time"].values
    gamma = ts["gamma"].sel(wheel="front").values
    lags = []
    for ti in _front_impacts(traj, TRACE_SECONDS - 0.5 * period)[:-1]:
        near = (t >= ti - period / 2) & (t <= ti + period / 2)
        if near.sum() > 2:
            lags.append((t[near][np.argmin(gamma[near])] - ti) / period)
    return (float(np.mean(lags)), float(np.ptp(lags)), len(lags)) if lags else None


def claim_phase(runs: dict[str, Trajectory]) -> Claim:
    """Fig. 6b: 'when the gamma_f curve reaches a trough, theta_f is precisely at peak'."""
    paper = "gamma_f reaches its trough exactly when theta_f peaks (at the front impact)"
    parts, hits = [], []
    for name, traj in runs.items():
        lag = trough_lag(traj)
        if lag is None:
            parts.append(f"{name}: does not walk")
            hits.append(0)
            continue
        parts.append(f"{name}: the trough comes {lag[0]:+.2f} step periods from the peak "
                     f"(mean of {lag[2]} steps, spread {lag[1]:.2f})")
        hits.append(2 if abs(lag[0]) <= 0.1 else (1 if abs(lag[0]) <= 0.25 else 0))
    verdict = "agrees" if min(hits) == 2 else ("partly" if max(hits) else "differs")
    return Claim("phase of gamma_f and theta_f (Fig. 6b)", paper, "; ".join(parts), verdict)


def _largest_tension(traj: Trajectory) -> float:
    ts = traj.timeseries.sel(time=slice(traj.t_final - TRACE_SECONDS, None))
    return float(np.max(np.abs(ts["tension"].values)))


def claim_tension(pairs: dict[str, tuple[Trajectory, Trajectory]]) -> Claim:
    """Fig. 7a: the valley's tensions are much larger than the best point's."""
    parts, ratios = [], []
    for name, (best, valley) in pairs.items():
        a, b = _largest_tension(best), _largest_tension(valley)
        ratios.append(b / a)
        parts.append(f"{name}: largest |tension| over the last 3 s {b:.2f} N in the valley, "
                     f"{a:.2f} N at the best point (ratio {b / a:.2f})")
    verdict = "agrees" if min(ratios) > 1.5 else ("partly" if max(ratios) > 1 else "differs")
    return Claim("tension in the valley (Fig. 7a)", "significantly larger than at the best point",
                 "; ".join(parts), verdict)


def _fig8_rows(ds: xr.Dataset):
    """Per k, by ratio: the ratios, the speeds, the walking mask (outcome codes) and Fig. 8's
    gait classes."""
    from ..plots.study import gait_class  # loads matplotlib: only once the claims are evaluated

    for k in ds["k"].values:
        row = ds.sel(k=k).sortby("ratio")
        codes = row["outcome"].values
        classes = [gait_class(o, p) for o, p in zip(codes, row["gait_period"].values)]
        yield float(k), row["ratio"].values, row["speed_mps"].values, codes == WALKING, classes


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1]) if len(x) > 2 else float("nan")


def claim_mass_ratio(ds: xr.Dataset) -> list[Claim]:
    single, doubling, trend = [], [], []
    n_neg = n_k = 0
    for k, r, v, w, classes in _fig8_rows(ds):
        n_walk = int(w.sum())
        n_one = classes.count("period-1")
        single.append(f"k = {k:g}: {n_one}/{n_walk} walking ratios period-1"
                      + (f", {len(classes) - n_walk} not walking" if n_walk < len(classes) else ""))
        seq = ", ".join(f"{x:g}:{c.replace('period-', 'P').replace('multi-Pperiod', 'M')}"
                        for x, c in zip(r, classes))
        if k == 200.0:
            doubling.append(seq.replace("not walking", "-"))
        rho = _spearman(r[w], v[w]) if w.sum() > 2 else float("nan")
        fastest = r[w][np.argmax(v[w])] if w.any() else float("nan")
        trend.append(f"k = {k:g}: rank correlation {rho:+.2f}, fastest at m/m_l = {fastest:g}")
        n_k += 1
        n_neg += rho < 0
    walk200 = next(([c for c, ok in zip(cl, w) if ok] for k, _, _, w, cl in _fig8_rows(ds)
                    if k == 200.0), [])
    multi = [c for c in walk200 if c != "period-1"]
    first_multi = next((i for i, c in enumerate(walk200) if c != "period-1"), None)
    doubles = bool(multi) and walk200[0] == "period-1" and first_multi is not None
    classes_all, others_single = [], True
    for k, _, _, w, cl in _fig8_rows(ds):
        walks = [c for c, ok in zip(cl, w) if ok]
        classes_all += walks
        others_single &= k == 200.0 or all(c == "period-1" for c in walks)
    share = classes_all.count("period-1") / max(1, len(classes_all))
    return [
        Claim("Fig. 8: gaits", "stable single-period walking in most cases",
              f"{100 * share:.0f} % of walking points are period-1 ({'; '.join(single)})",
              "agrees" if share >= 0.8 else ("partly" if share >= 0.5 else "differs")),
        Claim("Fig. 8: period doubling at k = 200",
              "at k = 200 N/m, double- and multi-period gaits appear as m / m_l grows",
              "k = 200 N/m, m/m_l:gait (P1 period-1, P2 period-2, M multi, - not walking): "
              + doubling[0] + ("; other k all period-1" if others_single else ""),
              "agrees" if doubles and others_single else ("partly" if doubles or multi
                                                          else "differs")),
        Claim("Fig. 8: lighter leg", "faster when the leg/spine mass ratio is lower",
              "; ".join(trend) + " (a negative correlation: faster with a lighter leg)",
              "agrees" if n_neg == n_k else ("partly" if n_neg else "differs")),
    ]


def evaluate_claims(fig4: xr.Dataset, fig8: xr.Dataset, best: dict, valley: dict,
                    traces: dict[str, Trajectory]) -> list[Claim]:
    """Every claim, from the sweeps and the 40 s traces at our fastest / slowest cells and at
    the paper's best point and valley (``traces`` keys: fastest, slowest, paper best,
    paper valley)."""
    claims = [claim_extremum(fig4, PAPER_PEAKS[0], True),
              claim_extremum(fig4, PAPER_PEAKS[1], True),
              claim_extremum(fig4, PAPER_VALLEY, False), claim_global(fig4, best, valley)]
    claims += claim_failures(fig4)
    claims += claim_gait_periods(fig4, best, valley)
    claims.append(claim_phase({"at the paper's best point": traces["paper best"],
                               "at our fastest cell": traces["fastest"]}))
    claims.append(claim_tension({"paper's points": (traces["paper best"], traces["paper valley"]),
                                 "our cells": (traces["fastest"], traces["slowest"])}))
    claims += claim_mass_ratio(fig8)
    return claims


VERDICT_RULES = (
    "Verdicts are computed from the numbers (`spinewalk/studies/claims.py`). A peak (valley) "
    "agrees when our cell there is a local maximum (minimum) among its 8 neighbours and in the "
    "fastest (slowest) quarter of walking cells, partly when one of the two holds. The best / "
    "worst cells agree when ours are the paper's cells. A failure region (the grid cut in thirds "
    "of alpha and of kappa) agrees when the paper's outcome is the majority there, partly when "
    "it occurs there or elsewhere; tipping is 'fell' or, with stop_on_lift_off, 'lifted_off'. "
    "Gait claims compare gait periods (the smallest n with a "
    "repeating Poincare state, docs/model.md) at the paper's cell and at ours: agrees when both "
    "match, partly when one does. The phase of gamma_f agrees within 0.1 step periods at both "
    "points (partly: 0.25 at one). The valley's tension agrees when its largest |tension| is "
    "1.5 times the best point's for both pairs (partly: larger for one). Fig. 8: most gaits "
    "period-1 agrees at >= 80 % of walking points; period doubling agrees when k = 200 starts "
    "period-1 and turns period-2 or multi-period as m/m_l grows while the other k stay "
    "period-1; the lighter leg agrees when speed and m/m_l are negatively rank-correlated for "
    "every k (partly: for some).")


# ---- report.md ----------------------------------------------------------------------------------
