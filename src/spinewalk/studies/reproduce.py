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

The work is split: :mod:`.paper` holds the paper's points and the types (:class:`Plan`,
:class:`Claim`, :class:`Reproduction`), :mod:`.claims` sets the claims against our numbers and
:mod:`.report` writes report.md; this module runs the sweeps and traces and draws the figures.
Every name of those modules is importable from here.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import xarray as xr

from ..model.params import ParameterError, make_config
from ..simulate import Trajectory, simulate
from .agreement import fig4_agreement
from .claims import (
    VERDICT_RULES,
    claim_extremum,
    claim_failures,
    claim_gait_periods,
    claim_global,
    claim_mass_ratio,
    claim_phase,
    claim_tension,
    evaluate_claims,
    regions,
    trough_lag,
)
from .paper import (
    FIG8_K,
    PAPER_BEST,
    PAPER_PEAKS,
    PAPER_VALLEY,
    TRACE_SECONDS,
    Claim,
    Plan,
    Reproduction,
    pct,
)
from .report import write_report
from .sweep import OUTCOMES, WALKING, best_point, labels, outcome_counts, run_sweep

__all__ = ["FIG8_K", "OUTCOMES", "PAPER_BEST", "PAPER_PEAKS", "PAPER_VALLEY", "TRACE_SECONDS",
           "VERDICT_RULES", "WALKING", "Claim", "Plan", "Reproduction", "best_point",
           "claim_extremum", "claim_failures", "claim_gait_periods", "claim_global",
           "claim_mass_ratio", "claim_phase", "claim_tension", "draw_figures", "evaluate_claims",
           "labels", "mass_ratio_sweep", "outcome_counts", "pct", "phase_figure", "regions",
           "reproduce", "run_sweep", "shape_sweep", "trace", "trace_figure", "trough_lag",
           "write_report"]


# ---- the studies --------------------------------------------------------------------------------


def shape_sweep(plan: Plan, out: Path, workers: int | None, progress: bool,
                params: Mapping[str, Any] | None = None) -> xr.Dataset:
    """Fig. 4's data: every summary over alpha x kappa (``params``: the other parameters)."""
    store = out / ("fig4-quick.zarr" if plan.quick else "fig4.zarr")
    return run_sweep({"alpha": plan.alpha, "kappa": plan.kappa}, dict(params or {}), store=store,
                     workers=workers, progress=progress).load()


def mass_ratio_sweep(plan: Plan, out: Path, workers: int | None, progress: bool,
                     params: Mapping[str, Any] | None = None) -> xr.Dataset:
    """Fig. 8's data: k x m_l at the paper's best shape, with m_l = m / ratio (I_l follows m_l
    unless ``params`` sets it: left unset, the rod stays uniform, I_l = m_l L^2 / 12)."""
    m = make_config(**dict(params or {})).walker.m
    m_l = [m / r for r in plan.ratios]
    store = out / ("fig8-quick.zarr" if plan.quick else "fig8.zarr")
    ds = run_sweep({"k": list(FIG8_K), "m_l": m_l},
                   {**dict(params or {}), "alpha": PAPER_BEST[0], "kappa": PAPER_BEST[1]},
                   store=store, workers=workers, progress=progress).load()
    ratio = xr.DataArray(m / ds["m_l"].values, dims="m_l",
                         attrs={"description": "leg/spine mass ratio m / m_l"})
    return ds.assign_coords(ratio=ratio)


def trace(point: dict[str, Any], params: Mapping[str, Any] | None = None) -> Trajectory:
    """A run with its time series at a point of the Fig. 4 sweep (``params``: the others)."""
    return simulate(**{**dict(params or {}), "alpha": point["alpha"], "kappa": point["kappa"]})


# ---- figures (matplotlib loads here, on first use) -----------------------------------------------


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
    where = lambda p: f"alpha = {p['alpha']:g} deg, kappa = {pct(p['kappa'])}"  # noqa: E731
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


def _command(quick: bool, params: Mapping[str, Any]) -> str:
    """The command line that makes this reproduction (for report.md)."""
    sets = " ".join(f"--set {k}={v}" for k, v in params.items())
    return " ".join(filter(None, ["spinewalk reproduce", "--quick" if quick else "", sets]))


# ---- the entry point ----------------------------------------------------------------------------


def reproduce(out: str | Path = "reproduction", *, quick: bool = False,
              workers: int | None = None, progress: bool = False,
              params: Mapping[str, Any] | None = None, command: str | None = None
              ) -> Reproduction:
    """Regenerate the paper's Fig. 4-8, a GIF and report.md in ``out`` (see the module doc).

    ``quick``: a coarse version (about 40 shapes, 20 mass ratios, a short GIF) in well under a
    minute. ``params``: the parameters that are not swept (docs/model.md names; default: the
    model's defaults), e.g. a preset's, ``dict(spinewalk.preset("NAME").flat())``; ``command``:
    how the report says it was made. Raises ParameterError for bad parameters, or if ``out``
    holds sweeps of another spinewalk version or other parameters.
    """
    params = dict(params or {})
    make_config(**params)  # bad parameters are refused before anything is written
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

    fig4 = shape_sweep(plan, out, workers, progress, params)
    lap(f"Fig. 4 sweep ({fig4['outcome'].size} runs)")
    best = best_point(fig4, "speed_mps", "max")
    valley = best_point(fig4, "speed_mps", "min")
    if best is None:
        raise ParameterError("no cell of the Fig. 4 sweep walks; nothing to trace")
    traces = {"fastest": trace(best, params), "slowest": trace(valley, params),
              "paper best": trace(dict(zip(("alpha", "kappa"), PAPER_BEST)), params),
              "paper valley": trace(dict(zip(("alpha", "kappa"), PAPER_VALLEY)), params)}
    lap("traces at our fastest and slowest cells and the paper's points")
    fig8 = mass_ratio_sweep(plan, out, workers, progress, params)
    lap(f"Fig. 8 sweep ({fig8['outcome'].size} runs)")
    rep = Reproduction(out, out / "report.md", [], fig4, fig8, best, valley, [], timings,
                       params, command or _command(quick, params))
    rep.claims = evaluate_claims(fig4, fig8, best, valley, traces)
    rep.agreement = fig4_agreement(fig4)
    files = draw_figures(out, fig4, fig8, traces["fastest"], traces["slowest"], best, valley,
                         plan)
    lap("figures and animation")
    write_report(rep.report, rep, plan, files, traces)
    rep.files = [*files.values(), rep.report]
    return rep
