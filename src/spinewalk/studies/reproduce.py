"""The paper's results, reproduced with this model: Fig. 4-8, an animation, and report.md.

One entry point, :func:`reproduce`, returning a :class:`Reproduction`. It runs, with docs/model.md's
defaults (Table I plus docs/model.md's choices for what the paper omits):

- Fig. 4: walking speed over alpha x kappa (alpha = 90..175 deg step 5, d = 0.1..1.4 m step 0.1,
  i.e. kappa = d / L in steps of 1/15), as a surface, a top view and a map of every cell's outcome;
- Fig. 5: the steady-state phase plane of the front half at the sweep's fastest point;
- Fig. 6 / 7: tensions and theta_f, gamma_f over the last 3 s at the fastest and the slowest
  walking point (the paper's "valley");
- Fig. 8: speed and gait period against the leg/spine mass ratio m / m_l (leg mass m fixed, the
  rod's inertia following its mass) for k = 200, 500, 1000, 2000 N/m at the paper's best shape;
- a GIF of the walker at the fastest point;
- report.md: the figures, every parameter, and each claim of the paper against our numbers.

The sweeps are stored (``fig4.zarr``, ``fig8.zarr`` in the output directory), so an interrupted
reproduction resumes where it stopped.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .. import __version__
from ..model.params import Config, ParameterError
from ..simulate import Trajectory, simulate
from .sweep import OUTCOMES, best_point, labels, outcome_counts, run_sweep

# What the paper reports (section III-B), in its own coordinates.
PAPER_PEAKS = ((135.0, 7 / 15), (150.0, 12 / 15))  # "alpha = 135 deg, kappa = 46.7 %" and 150/80
PAPER_VALLEY = (120.0, 9 / 15)  # "alpha = 120 deg and kappa = 60 %"
PAPER_BEST = (150.0, 12 / 15)  # Fig. 6: "the best performance point"
FIG8_K = (200.0, 500.0, 1000.0, 2000.0)  # N/m
TRACE_SECONDS = 3.0  # Fig. 6 and 7 show the last 3 s
WALKING = OUTCOMES.index("walking")


@dataclass(frozen=True)
class Plan:
    """The grids and sizes of one reproduction (full, or --quick)."""

    quick: bool
    alpha: list[float]
    kappa: list[float]
    ratios: list[float]
    gif_seconds: float
    gif_fps: float

    @classmethod
    def make(cls, quick: bool) -> Plan:
        if quick:
            # Coarse, but holding the paper's named points (135/46.7 %, 150/80 %, 120/60 %).
            return cls(True, [90.0, 105.0, 120.0, 135.0, 150.0, 165.0],
                       [i / 15 for i in (1, 3, 5, 7, 9, 12, 14)],
                       [0.5, 1.0, 2.0, 3.0, 4.0], 1.5, 8.0)
        return cls(False, [float(a) for a in range(90, 180, 5)],
                   [i / 15 for i in range(1, 15)],  # d = 0.1..1.4 m over L = 1.5 m
                   [round(0.2 * i, 10) for i in range(1, 26)], 3.0, 20.0)


@dataclass
class Claim:
    """One statement of the paper set against what this model shows."""

    topic: str
    paper: str
    ours: str
    verdict: str  # "agrees", "partly", "differs"


@dataclass
class Reproduction:
    """What :func:`reproduce` made: the data, the figures, the claims and report.md."""

    out: Path
    report: Path
    files: list[Path]
    fig4: xr.Dataset
    fig8: xr.Dataset
    best: dict[str, Any]
    valley: dict[str, Any]
    claims: list[Claim]
    timings: dict[str, float] = field(default_factory=dict)


# ---- the studies --------------------------------------------------------------------------------


def shape_sweep(plan: Plan, out: Path, workers: int | None, progress: bool) -> xr.Dataset:
    """Fig. 4's data: every summary over alpha x kappa."""
    store = out / ("fig4-quick.zarr" if plan.quick else "fig4.zarr")
    return run_sweep({"alpha": plan.alpha, "kappa": plan.kappa}, store=store, workers=workers,
                     progress=progress).load()


def mass_ratio_sweep(plan: Plan, out: Path, workers: int | None, progress: bool) -> xr.Dataset:
    """Fig. 8's data: k x m_l at the paper's best shape, with m_l = m / ratio (I_l follows m_l:
    it is left unset, so the rod stays uniform, I_l = m_l L^2 / 12)."""
    m = Config().walker.m
    m_l = [m / r for r in plan.ratios]
    store = out / ("fig8-quick.zarr" if plan.quick else "fig8.zarr")
    ds = run_sweep({"k": list(FIG8_K), "m_l": m_l},
                   {"alpha": PAPER_BEST[0], "kappa": PAPER_BEST[1]}, store=store,
                   workers=workers, progress=progress).load()
    ratio = xr.DataArray(m / ds["m_l"].values, dims="m_l",
                         attrs={"description": "leg/spine mass ratio m / m_l"})
    return ds.assign_coords(ratio=ratio)


def trace(point: dict[str, Any]) -> Trajectory:
    """A 40 s run with its time series at a point of the Fig. 4 sweep."""
    return simulate(alpha=point["alpha"], kappa=point["kappa"])


# ---- figures ------------------------------------------------------------------------------------


def _pct(kappa: float) -> str:
    return f"{100 * kappa:.1f} %"


def trace_figure(traj: Trajectory, path: Path, title: str) -> Path:
    """Paper Fig. 6 / 7: (a) the four tensions, (b) theta_f and gamma_f, over the last 3 s."""
    import matplotlib.pyplot as plt

    from ..plots.trajectory import angles, tensions

    fig, (a, b) = plt.subplots(2, 1, figsize=(9.5, 6), constrained_layout=True, sharex=True)
    tensions(traj, a, TRACE_SECONDS)
    angles(traj, b, TRACE_SECONDS)
    a.set_xlabel("")  # the time axis is shared: labelled once, under (b)
    a.set_title("(a) tensions on the 4 edges of the spine", fontsize=9)
    b.set_title(r"(b) angular position of $\theta_f$ and $\gamma_f$", fontsize=9)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def phase_figure(traj: Trajectory, path: Path, title: str) -> Path:
    """Paper Fig. 5: the front wheel's and the front rod's phase planes, side by side."""
    import matplotlib.pyplot as plt

    from ..plots.trajectory import phase_plane

    fig = phase_plane(traj)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def draw_figures(out: Path, fig4: xr.Dataset, fig8: xr.Dataset, best_traj: Trajectory,
                 valley_traj: Trajectory, best: dict, valley: dict, plan: Plan) -> dict[str, Path]:
    from ..plots.animation import animate
    from ..plots.study import fig4 as draw_fig4
    from ..plots.study import mass_ratio_figure

    marks = [("paper peaks", PAPER_PEAKS[0][1], PAPER_PEAKS[0][0], "ws"),
             ("", PAPER_PEAKS[1][1], PAPER_PEAKS[1][0], "ws"),
             ("paper valley", PAPER_VALLEY[1], PAPER_VALLEY[0], "wv"),
             ("our fastest", best["kappa"], best["alpha"], "r*"),
             ("our slowest", valley["kappa"], valley["alpha"], "mD")]
    marks[1] = ("_paper peak 2", *marks[1][1:])  # "_": one legend entry for both peaks
    files = {"fig4": out / "fig4_speed.png"}
    draw_fig4(fig4, files["fig4"], marks=marks)
    where = lambda p: f"alpha = {p['alpha']:g} deg, kappa = {_pct(p['kappa'])}"  # noqa: E731
    files["fig5"] = phase_figure(best_traj, out / "fig5_phase_plane.png",
                                 f"Fig. 5: phase planes at our fastest point, {where(best)}")
    files["fig6"] = trace_figure(best_traj, out / "fig6_fastest.png",
                                 f"Fig. 6: last 3 s at our fastest point, {where(best)}, "
                                 f"{best['speed_mps']:.4f} m/s")
    files["fig7"] = trace_figure(valley_traj, out / "fig7_slowest.png",
                                 f"Fig. 7: last 3 s at our slowest walking point (valley), "
                                 f"{where(valley)}, {valley['speed_mps']:.4f} m/s")
    files["fig8"] = out / "fig8_mass_ratio.png"
    mass_ratio_figure(fig8, files["fig8"])
    files["gif"] = animate(best_traj, out / "walker_fastest.gif", seconds=plan.gif_seconds,
                           fps=plan.gif_fps)
    return files


# ---- the paper's claims against our numbers -----------------------------------------------------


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
    return f"alpha = {a:g} deg, kappa = {_pct(k)}"


def claim_extremum(ds: xr.Dataset, point: tuple[float, float], fastest: bool) -> Claim:
    """A peak (fastest=True) or the valley of the paper, at our grid cell nearest to it."""
    grid = _speed_grid(ds)
    i, j = _index(ds, *point)
    v = grid[i, j]
    what = "peak" if fastest else "valley"
    paper = (f"a {what} of walking speed near alpha = {point[0]:g} deg, kappa = "
             f"{_pct(point[1])}")
    if not np.isfinite(v):
        out = labels(ds["outcome"]).values[i, j]
        return Claim(f"Fig. 4 {what}", paper, f"{_cell_text(ds, i, j)} does not walk ({out})",
                     "differs")
    near = _neighbours(grid, i, j)
    near = near[np.isfinite(near)]
    rank, n = _rank(grid, v, fastest)
    local = bool(near.size) and (v >= near.max() if fastest else v <= near.min())
    word = "fastest" if fastest else "slowest"
    extreme = near.max() if fastest else near.min()
    shape = ("a local maximum" if fastest else "a local minimum") if local \
        else "not a local extremum"
    ours = (f"{v:.4f} m/s at {_cell_text(ds, i, j)}: {rank}{_ordinal(rank)} {word} of {n} "
            f"walking cells; {shape} (its 8 neighbours span {near.min():.4f}..{near.max():.4f} "
            f"m/s{'' if local else f', {extreme:.4f} beyond it'})")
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
            f"{_pct(best['kappa'])}; slowest walking {valley['speed_mps']:.4f} m/s at "
            f"alpha = {valley['alpha']:g} deg, kappa = {_pct(valley['kappa'])}; walking cells "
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


def _region_text(ds: xr.Dataset, sl: tuple[slice, slice]) -> tuple[str, dict[str, int]]:
    out = labels(ds["outcome"]).transpose("alpha", "kappa").values[sl]
    a, k = ds["alpha"].values[sl[0]], ds["kappa"].values[sl[1]]
    names, counts = np.unique(out, return_counts=True)
    tally = dict(zip(names.tolist(), counts.tolist()))
    box = (f"alpha {a.min():g}..{a.max():g} deg x kappa {_pct(k.min())}..{_pct(k.max())}")
    return box + ": " + ", ".join(f"{v} {n}" for n, v in sorted(tally.items(),
                                                                   key=lambda t: -t[1])), tally


def claim_failures(ds: xr.Dataset) -> list[Claim]:
    """The paper's three failure regions and causes, against the outcomes in those thirds."""
    reg = regions(ds)
    cases = [("upper-middle", "collapsed", "the spine collapses: the cables' tension is too "
              "small to hold it"),
             ("bottom-right", "stalled", "walking stops: the spine dissipates too much energy"),
             ("bottom-left", "fell", "it tips forward or backward: the spine's centre of mass "
              "is too high")]
    claims = []
    everywhere = outcome_counts(ds)
    for name, expected, cause in cases:
        text, tally = _region_text(ds, reg[name])
        n = sum(tally.values())
        hit = tally.get(expected, 0)
        where = [r for r, sl in reg.items() if _region_text(ds, sl)[1].get(expected, 0)]
        ours = f"{name} third ({text})"
        ours += (f"; '{expected}' occurs in the {', '.join(where)} third(s)" if where
                 else f"; '{expected}' occurs nowhere on the grid")
        if name == "upper-middle" and everywhere.get("collapsed"):
            cause_text = _causes_of(ds, "collapsed")
            ours += f"; collapse causes on the grid: {cause_text}"
        verdict = "agrees" if hit > n / 2 else ("partly" if hit or where else "differs")
        claims.append(Claim(f"failures, {name} of Fig. 4(b)", f"{name}: {cause}", ours, verdict))
    return claims


def _causes_of(ds: xr.Dataset, outcome: str) -> str:
    out = labels(ds["outcome"]).values.ravel()
    cause = labels(ds["cause"]).values.ravel()[out == outcome]
    names, counts = np.unique(cause, return_counts=True)
    return ", ".join(f"{c} ({n})" for n, c in sorted(zip(counts, names), reverse=True))


def _gait_text(ds: xr.Dataset, i: int, j: int) -> tuple[str, int | None]:
    out = labels(ds["outcome"]).transpose("alpha", "kappa").values[i, j]
    if out != "walking":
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
    from ..plots.study import gait_class

    for k in ds["k"].values:
        row = ds.sel(k=k).sortby("ratio")
        classes = [gait_class(o, p) for o, p in zip(row["outcome"].values,
                                                    row["gait_period"].values)]
        yield float(k), row["ratio"].values, row["speed_mps"].values, classes


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    rx, ry = np.argsort(np.argsort(x)), np.argsort(np.argsort(y))
    return float(np.corrcoef(rx, ry)[0, 1]) if len(x) > 2 else float("nan")


def claim_mass_ratio(ds: xr.Dataset) -> list[Claim]:
    single, doubling, trend = [], [], []
    n_neg = n_k = 0
    for k, r, v, classes in _fig8_rows(ds):
        walking = [c != "not walking" for c in classes]
        n_walk = sum(walking)
        n_one = classes.count("period-1")
        single.append(f"k = {k:g}: {n_one}/{n_walk} walking ratios period-1"
                      + (f", {len(classes) - n_walk} not walking" if n_walk < len(classes) else ""))
        seq = ", ".join(f"{x:g}:{c.replace('period-', 'P').replace('multi-Pperiod', 'M')}"
                        for x, c in zip(r, classes))
        if k == 200.0:
            doubling.append(seq.replace("not walking", "-"))
        w = np.array(walking)
        rho = _spearman(r[w], v[w]) if w.sum() > 2 else float("nan")
        fastest = r[w][np.argmax(v[w])] if w.any() else float("nan")
        trend.append(f"k = {k:g}: rank correlation {rho:+.2f}, fastest at m/m_l = {fastest:g}")
        n_k += 1
        n_neg += rho < 0
    k200 = next((c for k, _, _, c in _fig8_rows(ds) if k == 200.0), [])
    walk200 = [c for c in k200 if c != "not walking"]
    multi = [c for c in walk200 if c != "period-1"]
    first_multi = next((i for i, c in enumerate(walk200) if c != "period-1"), None)
    doubles = bool(multi) and walk200[0] == "period-1" and first_multi is not None
    others_single = all(
        c in ("period-1", "not walking") for k, _, _, cl in _fig8_rows(ds) if k != 200.0
        for c in cl)
    classes_all = [c for _, _, _, cl in _fig8_rows(ds) for c in cl if c != "not walking"]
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
    "Verdicts are computed from the numbers (`spinewalk/reproduce.py`). A peak (valley) "
    "agrees when our cell there is a local maximum (minimum) among its 8 neighbours and in the "
    "fastest (slowest) quarter of walking cells, partly when one of the two holds. The best / "
    "worst cells agree when ours are the paper's cells. A failure region (the grid cut in thirds "
    "of alpha and of kappa) agrees when the paper's outcome is the majority there, partly when "
    "it occurs there or elsewhere. Gait claims compare gait periods (the smallest n with a "
    "repeating Poincare state, docs/model.md) at the paper's cell and at ours: agrees when both "
    "match, partly when one does. The phase of gamma_f agrees within 0.1 step periods at both "
    "points (partly: 0.25 at one). The valley's tension agrees when its largest |tension| is "
    "1.5 times the best point's for both pairs (partly: larger for one). Fig. 8: most gaits "
    "period-1 agrees at >= 80 % of walking points; period doubling agrees when k = 200 starts "
    "period-1 and turns period-2 or multi-period as m/m_l grows while the other k stay "
    "period-1; the lighter leg agrees when speed and m/m_l are negatively rank-correlated for "
    "every k (partly: for some).")


# ---- report.md ----------------------------------------------------------------------------------


def _md(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _parameter_table() -> list[str]:
    from ..model.params import SECTIONS

    c = Config()
    flat = c.flat()
    rows = ["| parameter | value | meaning |", "| --- | --- | --- |"]
    for _section, model in SECTIONS.items():
        for name, info in model.model_fields.items():
            value = flat[name]
            shown = f"{value:.6g}" if isinstance(value, float) else str(value)
            rows.append(f"| `{name}` | {shown} | {_md(info.description or '')} |")
    return rows


def _trace_line(name: str, traj: Trajectory) -> str:
    s, c = traj.summary(), traj.config.spine
    head = f"{name} (alpha = {c.alpha:g} deg, kappa = {_pct(c.kappa)}): {s['outcome']}"
    if s["speed_mps"] is None:
        return head + f" ({s['cause']} at t = {s['t_end_s']:.3f} s)"
    return (head + f", speed {s['speed_mps']:.4f} m/s, step period {s['step_period_s']:.4f} s, "
            f"gait period {s['gait_period'] or 'none'}, phase lag {s['phase_lag']:.3f}, "
            f"smallest normal force {s['min_normal_force_N']:.3f} N, energy residual "
            f"{s['energy_residual_rel']:.1e}")


def write_report(path: Path, rep: Reproduction, plan: Plan, files: dict[str, Path],
                 traces: dict[str, Trajectory]) -> Path:
    f4, f8 = rep.fig4, rep.fig8
    rel = {k: p.name for k, p in files.items()}
    counts = outcome_counts(f4)
    lines = [
        "# The paper's results, reproduced with spinewalk",
        "",
        f"Made by `spinewalk reproduce{' --quick' if plan.quick else ''}` (spinewalk "
        f"{__version__}) with docs/model.md's defaults: Table I of the paper plus docs/model.md's "
        "choices for what it omits (N = 8 legs, m_l = 0.5 kg, a uniform rod, a = 0, natural "
        "lengths = the rest shape, linear cables). Those choices change the results: the "
        "paper's figures cannot be matched number for number, and this report says where our "
        "model agrees with the paper's claims and where it does not.",
        "",
    ]
    if plan.quick:
        lines += ["**This is the `--quick` version: a coarse grid, so the verdicts are only "
                  "indicative. Run `spinewalk reproduce` for the full study.**", ""]
    lines += [
        "## The paper's claims against this model", "",
        "| topic | the paper | this model | verdict |", "| --- | --- | --- | --- |",
        *[f"| {_md(c.topic)} | {_md(c.paper)} | {_md(c.ours)} | **{c.verdict}** |"
          for c in rep.claims],
        "",
        VERDICT_RULES,
        "",
        "## Fig. 4: walking speed over the spine's shape", "",
        f"alpha = {plan.alpha[0]:g}..{plan.alpha[-1]:g} deg ({len(plan.alpha)} values), "
        f"kappa = d/L = {', '.join(f'{k:.4g}' for k in plan.kappa)} ({len(plan.kappa)} values), "
        f"{f4['outcome'].size} runs of 40 s. Outcomes: "
        + ", ".join(f"{n} {k}" for k, n in counts.items()) + ".",
        "",
        f"![Fig. 4]({rel['fig4']})",
        "",
        "(a) surface, holes where the walker does not walk; (b) top view, blank cells do not walk; "
        "white squares: the paper's peaks, white triangle: the paper's valley, red star: our "
        "fastest cell, magenta diamond: our slowest walking cell; (c) the outcome of every cell "
        "with the guard that ended the run.",
        "",
        f"Fastest cell: **{rep.best['speed_mps']:.4f} m/s** at alpha = {rep.best['alpha']:g} "
        f"deg, kappa = {_pct(rep.best['kappa'])}. Slowest walking cell: "
        f"**{rep.valley['speed_mps']:.4f} m/s** at alpha = {rep.valley['alpha']:g} deg, "
        f"kappa = {_pct(rep.valley['kappa'])}.",
        "",
        "## Fig. 5: steady-state phase plane at the fastest cell", "",
        f"![Fig. 5]({rel['fig5']})", "",
        "## Fig. 6 and 7: the last 3 s at the fastest and the slowest walking cell", "",
        f"![Fig. 6]({rel['fig6']})", "", f"![Fig. 7]({rel['fig7']})", "",
    ]
    lines.append("The 40 s runs behind Fig. 5-7 and the claims:")
    lines.append("")
    for name, traj in traces.items():
        lines.append(f"- {_trace_line(name, traj)}")
    lines += [
        "",
        "## Fig. 8: the leg/spine mass ratio", "",
        f"At the paper's best shape (alpha = {PAPER_BEST[0]:g} deg, kappa = "
        f"{_pct(PAPER_BEST[1])}), leg (hub) mass m = {Config().walker.m:g} kg fixed, rod mass "
        f"m_l = m / ratio with the rod's inertia following its mass (I_l = m_l L^2 / 12), "
        f"ratio m / m_l = {', '.join(f'{r:g}' for r in plan.ratios)}, k = "
        f"{', '.join(f'{k:g}' for k in FIG8_K)} N/m ({f8['outcome'].size} runs).",
        "",
        f"![Fig. 8]({rel['fig8']})", "",
        "## The walker at the fastest cell", "",
        f"![walker]({rel['gif']})", "",
        "Cables are coloured by tension (red pulls, blue pushes: docs/model.md's cables are linear).",
        "",
        "## Every parameter used", "",
        "All runs use these values except the swept ones (Fig. 4: alpha, kappa; Fig. 8: k, m_l "
        "at alpha = 150 deg, kappa = 80 %). Sweeps keep no time series (output_rate = 0); the "
        "traces of Fig. 5-7 and the animation are sampled at the default output rate.",
        "",
        *_parameter_table(),
        "",
        "## Data and timings", "",
        "The sweeps are Zarr stores in this directory (`spinewalk sweep --store PATH --export "
        "x.nc` exports one); rerunning the command resumes them.",
        "",
        *[f"- {k}: {v:.2f} s" for k, v in rep.timings.items()],
        "",
    ]
    path.write_text("\n".join(lines))
    return path


# ---- the entry point ----------------------------------------------------------------------------


def reproduce(out: str | Path = "reproduction", *, quick: bool = False,
              workers: int | None = None, progress: bool = False) -> Reproduction:
    """Regenerate the paper's Fig. 4-8, a GIF and report.md in ``out`` (see the module doc).

    ``quick``: a coarse version (about 40 shapes, 20 mass ratios, a short GIF) in well under a
    minute. Raises ParameterError if ``out`` holds sweeps of another spinewalk version.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"--out {out} is a file; give a directory")
    out.mkdir(parents=True, exist_ok=True)
    plan = Plan.make(quick)
    timings: dict[str, float] = {}
    t0 = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t0
        now = time.perf_counter()
        timings[name] = now - t0
        t0 = now

    fig4 = shape_sweep(plan, out, workers, progress)
    lap(f"Fig. 4 sweep ({fig4['outcome'].size} runs)")
    best = best_point(fig4, "speed_mps", "max")
    valley = best_point(fig4, "speed_mps", "min")
    if best is None:
        raise ParameterError("no cell of the Fig. 4 sweep walks; nothing to trace")
    traces = {"fastest": trace(best), "slowest": trace(valley),
              "paper best": trace(dict(zip(("alpha", "kappa"), PAPER_BEST))),
              "paper valley": trace(dict(zip(("alpha", "kappa"), PAPER_VALLEY)))}
    lap("traces at our fastest and slowest cells and the paper's points")
    fig8 = mass_ratio_sweep(plan, out, workers, progress)
    lap(f"Fig. 8 sweep ({fig8['outcome'].size} runs)")
    rep = Reproduction(out, out / "report.md", [], fig4, fig8, best, valley, [], timings)
    rep.claims = evaluate_claims(fig4, fig8, best, valley, traces)
    files = draw_figures(out, fig4, fig8, traces["fastest"], traces["slowest"], best, valley,
                         plan)
    lap("figures and animation")
    write_report(rep.report, rep, plan, files, traces)
    rep.files = [*files.values(), rep.report]
    return rep
